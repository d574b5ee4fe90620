// Detectors: a residual, and a statistic on it that raises alarms.
//
// The primary detector is the paper's: the non-parametric CUSUM on r_k = |y_k - ref[k]|,
// S <- max(0, S + r - delta), alarm when S > threshold, then S restarts at 0 (the run goes on).
// It alone raises the result's alarms and their expectations, and the response follows it by
// default.
//
// Any number of further detectors watch the same run side by side, each a residual generator
// and a statistic, so that the tube's co-design can be compared with the detectors people
// already use on the same samples. They only read the loop: nothing they compute feeds back,
// unless the response names them as its triggers (ResponseConfig).
//   residuals  tube      y_k - ref[k] (with the tube off: the plain MPC's N-step prediction error)
//              one_step  y_k - h(f(x^_{k-1}, u_{k-1})), the model's one-step prediction from the
//                        previous measurement (x^: the controller's estimate, its measured states
//                        the reading) and the commanded input (bad-data residual)
//              observer  the innovation y_k - x^_{k|k-1} of an extended Kalman filter on the
//                        controller's model, with covariance S_k (Murguia & Ruths)
//   statistics cusum     S <- max(0, S + |r| - delta) > threshold
//              chi2      sum over the last `window` steps of r' Sigma^-1 r > threshold, Sigma the
//                        observer's S_k, else diag(sigma^2)
//              stateless |r| > threshold
//              ewma      z <- lambda |r| + (1 - lambda) z > threshold
// |r| is the Euclidean norm. Step 0 has no residual: every statistic is 0 there.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "engine/checkpoint.hpp"
#include "engine/config.hpp"
#include "engine/plant.hpp"
#include "engine/sample.hpp"

namespace tubeguard::engine {

using Mat =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxDim, kMaxDim>;

// A statistic on a residual vector, with its own state: the primary detector's CUSUM and every
// watching detector's alike.
class Statistic {
 public:
  struct Update {
    double statistic;  // before any reset
    bool alarm;
  };
  explicit Statistic(const DetectorSpec& spec);

  // r and, for chi2, the inverse of its covariance.
  Update update(const Vec& r, const Mat& inverse_covariance) {
    return update(input(r, inverse_covariance));
  }
  // What the statistic takes in from r: |r|, or r' Sigma^-1 r for chi2.
  double input(const Vec& r, const Mat& inverse_covariance) const;
  // One step on an input of input().
  Update update(double input);
  double statistic() const { return s_; }
  // The primary's parameters in force (events and live commands change them).
  void retune(const DetectorConfig& c) {
    delta_ = c.delta;
    threshold_ = c.threshold;
  }
  void save(ByteWriter& w) const;
  void restore(ByteReader& r);
  // The statistic alone, for one without a window: the primary's checkpoint holds just S.
  void save_statistic(ByteWriter& w) const { w.f64(s_); }
  void restore_statistic(ByteReader& r) { s_ = r.f64(); }

 private:
  DetectorSpec::Type type_;
  double delta_, threshold_, lambda_;
  bool reset_;
  double s_ = 0.0;
  std::vector<double> window_;  // chi2: the last `window` quadratic forms, a ring
  std::size_t next_ = 0, filled_ = 0;
};

// The primary detector as a statistic: the paper's CUSUM on the tube residual |y_k - ref[k]|,
// restarting after each alarm.
DetectorSpec primary_detector(const DetectorConfig& c);

// The extended Kalman filter of the observer residual, on the controller's model f with
// y = h(x): H selects the measured states and, for a computed output, is its Jacobian at x^-
// (then nu = y - h(x^-)). x^- = f(x^, u), P^- = F P F' + W; nu = y - H x^-,
// S = H P^- H' + V, K = P^- H' S^-1, x^ = x^- + K nu, P = (I - K H) P^- (I - K H)' + K V K'
// (Joseph's form, symmetric and positive whatever the rounding).
class Ekf {
 public:
  Ekf(const Plant& plant, const Vec& process_std, const Vec& sensor_std);

  // The first estimate (the controller's, from the first measurement): measured states with
  // the sensor's variance, the others with the model's.
  void start(const Vec& x);
  // The measurement update; returns the innovation, S in innovation_covariance().
  const Vec& correct(const Vec& y);
  // The time update with the commanded input.
  void predict(const double* u);

  const Vec& estimate() const { return x_; }
  const Mat& covariance() const { return P_; }
  const Mat& innovation_covariance() const { return S_; }
  void save(ByteWriter& w) const;
  void restore(ByteReader& r);

 private:
  const Plant& plant_;
  Mat W_, V_, H_;
  Vec x_, nu_;
  Mat P_, S_;
};

// One watching detector: its residual generator and its statistic.
class Detector {
 public:
  // sensor_std: the scenario's measurement noise, the default of sigma and of the observer's.
  Detector(const DetectorSpec& spec, const Plant& plant, const Vec& sensor_std);

  // Step k's measurement, reference (read by the tube residual) and the controller's estimate
  // of x_k from the sensors (read by one_step, and by the observer at step 0).
  DetectorReading observe(long k, const Vec& y, const Vec& ref, const Vec& x_hat);
  // Step k's commanded input, for the predictions of step k+1.
  void commanded(const Vec& u);

  // The residual of the last observe() (zero at step 0).
  const Vec& residual() const { return r_; }
  // What changes from step to step: the statistic, the filter, the last estimate and input.
  void save(ByteWriter& w) const;
  void restore(ByteReader& r);

 private:
  DetectorSpec spec_;
  const Plant& plant_;
  Statistic statistic_;
  Mat sigma_inverse_;  // diag(1 / sigma^2) for chi2 on tube and one_step
  Ekf ekf_;
  Vec x_prev_, u_prev_, r_;
};

}  // namespace tubeguard::engine
