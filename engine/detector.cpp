#include "engine/detector.hpp"

#include <Eigen/Cholesky>
#include <algorithm>
#include <stdexcept>

namespace tubeguard::engine {

// ---- Statistic --------------------------------------------------------------------------------

DetectorSpec primary_detector(const DetectorConfig& c) {
  DetectorSpec d;
  d.name = "primary";
  d.type = DetectorSpec::Type::cusum;
  d.residual = DetectorSpec::Residual::tube;
  d.delta = c.delta;
  d.threshold = c.threshold;
  d.reset = true;
  return d;
}

Statistic::Statistic(const DetectorSpec& spec)
    : type_(spec.type),
      delta_(spec.delta),
      threshold_(spec.threshold),
      lambda_(spec.lambda),
      reset_(spec.reset) {
  if (type_ == DetectorSpec::Type::chi2)
    window_.assign(static_cast<std::size_t>(std::max(spec.window, 1)), 0.0);
}

double Statistic::input(const Vec& r, const Mat& inverse_covariance) const {
  return type_ == DetectorSpec::Type::chi2 ? r.dot(inverse_covariance * r) : r.norm();
}

Statistic::Update Statistic::update(double input) {
  using Type = DetectorSpec::Type;
  double next = 0.0;
  switch (type_) {
    case Type::cusum:
      next = std::max(0.0, s_ + input - delta_);
      break;
    case Type::stateless:
      next = input;
      break;
    case Type::ewma:
      next = lambda_ * input + (1.0 - lambda_) * s_;
      break;
    case Type::chi2: {
      window_[next_] = input;
      next_ = (next_ + 1) % window_.size();
      filled_ = std::min(filled_ + 1, window_.size());
      // Summed afresh each step (a window of at most limits::max_window terms): a running sum
      // would drift from it over a long run.
      for (std::size_t i = 0; i < filled_; ++i) next += window_[i];
      break;
    }
  }
  const bool alarm = next > threshold_;
  s_ = next;
  if (alarm && reset_) {
    s_ = 0.0;
    std::fill(window_.begin(), window_.end(), 0.0);
    next_ = filled_ = 0;
  }
  return {next, alarm};
}

void Statistic::save(ByteWriter& w) const {
  w.f64(s_);
  w.doubles(window_);
  w.u64(next_);
  w.u64(filled_);
}

void Statistic::restore(ByteReader& r) {
  s_ = r.f64();
  r.doubles_into(window_.data(), window_.size());
  const auto size = static_cast<long>(window_.size());
  next_ =
      static_cast<std::size_t>(r.bounded(0, std::max(size - 1, 0L), "a chi2 window's next slot"));
  filled_ = static_cast<std::size_t>(r.bounded(0, size, "a chi2 window's count"));
}

// ---- Ekf --------------------------------------------------------------------------------------

Ekf::Ekf(const Plant& plant, const Vec& process_std, const Vec& sensor_std) : plant_(plant) {
  const int nx = plant.nx(), ny = plant.ny();
  W_ = process_std.array().square().matrix().asDiagonal();
  V_ = sensor_std.array().square().matrix().asDiagonal();
  H_ = Mat::Zero(ny, nx);
  for (int i = 0; i < ny; ++i)
    if (const int m = plant.measured(i); m >= 0) H_(i, m) = 1.0;
  x_ = Vec::Zero(nx);
  nu_ = Vec::Zero(ny);
  P_ = W_;
  S_ = V_;
}

void Ekf::start(const Vec& x) {
  x_ = x;
  P_ = W_;
  for (int i = 0; i < plant_.ny(); ++i)
    if (const int m = plant_.measured(i); m >= 0) P_(m, m) = V_(i, i);
  nu_ = Vec::Zero(plant_.ny());
  S_ = V_;
}

const Vec& Ekf::correct(const Vec& y) {
  const int nx = plant_.nx();
  if (const int ne = plant_.computed_outputs(); ne > 0) {
    // Linearised at the prediction: the computed outputs' rows of H are their gradients.
    double w[kMaxDim], jac[kMaxDim * kMaxDim], h[kMaxDim];
    plant_.output_values(x_.data(), w, jac);
    plant_.output(x_.data(), h);
    for (int i = 0, e = 0; i < plant_.ny(); ++i) {
      if (plant_.measured(i) >= 0) continue;
      for (int c = 0; c < nx; ++c) H_(i, c) = jac[c * ne + e];
      ++e;
    }
    nu_ = y - Eigen::Map<const Eigen::VectorXd>(h, plant_.ny());
  } else {
    nu_ = y - H_ * x_;
  }
  const Mat PHt = P_ * H_.transpose();
  S_ = H_ * PHt + V_;
  // K = P H' S^-1, with S symmetric positive definite (V > 0).
  const Eigen::LDLT<Mat> ldlt(S_);
  const Mat K = ldlt.solve(PHt.transpose()).transpose();
  x_ += K * nu_;
  const Mat I_KH = Mat::Identity(nx, nx) - K * H_;
  P_ = I_KH * P_ * I_KH.transpose() + K * V_ * K.transpose();
  return nu_;
}

void Ekf::predict(const double* u) {
  const int nx = plant_.nx();
  double next[kMaxDim], fx[kMaxDim * kMaxDim], fu[kMaxDim * kMaxDim];
  plant_.f(x_.data(), u, next);
  plant_.jacobian(x_.data(), u, fx, fu);
  const Eigen::Map<const Eigen::MatrixXd> F(fx, nx, nx);
  for (int i = 0; i < nx; ++i) x_[i] = next[i];
  P_ = F * P_ * F.transpose() + W_;
}

void Ekf::save(ByteWriter& w) const {
  w.vec(x_);
  w.vec(nu_);
  w.doubles(std::span<const double>(P_.data(), static_cast<std::size_t>(P_.size())));
  w.doubles(std::span<const double>(S_.data(), static_cast<std::size_t>(S_.size())));
}

void Ekf::restore(ByteReader& r) {
  const int nx = plant_.nx(), ny = plant_.ny();
  x_ = r.vec(nx);
  nu_ = r.vec(ny);
  P_.resize(nx, nx);
  S_.resize(ny, ny);
  r.doubles_into(P_.data(), static_cast<std::size_t>(P_.size()));
  r.doubles_into(S_.data(), static_cast<std::size_t>(S_.size()));
}

// ---- Detector ---------------------------------------------------------------------------------

namespace {

Vec or_default(const Vec& given, const Vec& fallback) { return given.size() ? given : fallback; }

Vec observer_process_std(const DetectorSpec& spec, int nx) {
  return spec.process_std.size() ? spec.process_std : Vec(Vec::Constant(nx, 1e-3));
}

}  // namespace

Detector::Detector(const DetectorSpec& spec, const Plant& plant, const Vec& sensor_std)
    : spec_(spec),
      plant_(plant),
      statistic_(spec),
      ekf_(plant, observer_process_std(spec, plant.nx()), or_default(spec.sensor_std, sensor_std)),
      x_prev_(Vec::Zero(plant.nx())),
      u_prev_(Vec::Zero(plant.nu())),
      r_(Vec::Zero(plant.ny())) {
  const int ny = plant.ny();
  sigma_inverse_ = Mat::Zero(ny, ny);
  if (spec.type == DetectorSpec::Type::chi2 && spec.residual != DetectorSpec::Residual::observer) {
    const Vec sigma = or_default(spec.sigma, sensor_std);
    if (sigma.size() != ny || !(sigma.array() > 0.0).all())
      throw std::invalid_argument("detector " + spec.name + ": chi2 needs sigma > 0");
    sigma_inverse_ = sigma.array().square().inverse().matrix().asDiagonal();
  }
  if (spec.residual == DetectorSpec::Residual::observer) {
    const Vec v = or_default(spec.sensor_std, sensor_std);
    if (v.size() != ny || !(v.array() > 0.0).all())
      throw std::invalid_argument("detector " + spec.name + ": the observer needs sensor_std > 0");
  }
}

DetectorReading Detector::observe(long k, const Vec& y, const Vec& ref, const Vec& x_hat) {
  using Residual = DetectorSpec::Residual;
  const bool first = k == 0;
  r_.setZero(y.size());
  const Mat* inverse = &sigma_inverse_;
  Mat s_inverse;
  switch (spec_.residual) {
    case Residual::tube:
      if (!first) r_ = y - ref;
      break;
    case Residual::one_step:
      if (!first) {
        double next[kMaxDim], y_next[kMaxDim];
        plant_.f(x_prev_.data(), u_prev_.data(), next);
        plant_.output(next, y_next);
        for (int i = 0; i < y.size(); ++i) r_[i] = y[i] - y_next[i];
      }
      break;
    case Residual::observer:
      if (first) {
        ekf_.start(x_hat);
      } else {
        r_ = ekf_.correct(y);
        const Mat& S = ekf_.innovation_covariance();
        s_inverse = Eigen::LDLT<Mat>(S).solve(Mat::Identity(S.rows(), S.cols()));
        inverse = &s_inverse;
      }
      break;
  }
  x_prev_ = x_hat;
  if (first) return {};
  const double in = statistic_.input(r_, *inverse);
  const Statistic::Update u = statistic_.update(in);
  return {u.statistic, u.statistic / spec_.threshold, u.alarm, in};
}

void Detector::save(ByteWriter& w) const {
  statistic_.save(w);
  ekf_.save(w);
  w.vec(x_prev_);
  w.vec(u_prev_);
  w.vec(r_);
}

void Detector::restore(ByteReader& r) {
  statistic_.restore(r);
  ekf_.restore(r);
  x_prev_ = r.vec(plant_.nx());
  u_prev_ = r.vec(plant_.nu());
  r_ = r.vec(plant_.ny());
}

void Detector::commanded(const Vec& u) {
  u_prev_ = u;
  if (spec_.residual == DetectorSpec::Residual::observer) ekf_.predict(u.data());
}

}  // namespace tubeguard::engine
