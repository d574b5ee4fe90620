// What the controller mirrors of Ipopt 3.11's internals, in one place: written against Ipopt
// 3.11 (the top-level CMakeLists.txt refuses another version), and to be read again against the
// sources of any other before the version there is changed.
//
// What Ipopt 3.11 derives from the NLP only when it builds its algorithm objects (OptimizeTNLP)
// and keeps through every ReOptimizeTNLP with warm_start_same_structure:
// - which variables are fixed, which bounds are finite and which rows are equalities: the index
//   maps behind every later bound, multiplier and Jacobian (TNLPAdapter::GetSpaces);
// - the gradient-based NLP scaling, computed at that solve's starting point
//   (OrigIpoptNLP::InitializeStructures, GradientScaling::DetermineScalingParametersImpl).
// Everything else (iterates, barrier parameter, filter, perturbations, the linear solver's pivot
// tolerance, the CPU-time start aside) is reset by each solve's IpoptAlgorithm::Initialize. A
// solve reuses the objects only where a fresh build would derive the same, so that its result
// does not depend on which earlier solve built them.
#pragma once

#include <IpIpoptApplication.hpp>
#include <IpTNLP.hpp>
#include <IpTaggedObject.hpp>

#include <vector>

namespace tubeguard::engine::ipopt_mirror {

struct Derived {
  std::vector<signed char> var, row;  // see kind() in ipopt_mirror.cpp
  double df = 1.0;                    // objective scaling
  std::vector<double> dc, dd;         // per equality / inequality row; empty: rows not scaled
  bool operator==(const Derived&) const = default;
  // Bounds a build refuses (lower above upper): left to a build, which reports them.
  bool consistent() const;
};

// Derived as Ipopt's build would derive it now, from the NLP's bounds and at the starting point
// z (vars values; fixed variables at their value, as TNLPAdapter evaluates them). Keeps its scratch
// and the Jacobian's structure from one call to the next: new_structure says that the structure
// may have changed since the last call.
class Deriver {
 public:
  Derived derive(Ipopt::TNLP& nlp, Ipopt::Index vars, Ipopt::Index rows, Ipopt::Index nnz_jac,
                 const double* z, bool new_structure);

 private:
  std::vector<double> xl_, xu_, gl_, gu_, xs_, grad_, jac_, rowmax_;
  std::vector<Ipopt::Index> jac_row_, jac_col_;
};

// The tag Ipopt's next changed object gets. Ipopt tells a changed vector or matrix from an
// unchanged one by its tag alone, and draws tags from a counter per thread (IpTaggedObject.hpp):
// objects kept from an earlier solve on another thread may hold tags this thread hands out
// again, so that a new iterate would pass for a cached one (TNLPAdapter's last point,
// TSymLinearSolver's last factored matrix).
Ipopt::TaggedObject::Tag next_tag();

// The max_cpu_time that limits a solve to `limit` seconds. Ipopt 3.11 counts max_cpu_time from
// the CPU time at which its IpoptData was first initialized, and a reused IpoptData keeps that
// start: without the offset the limit would cap the sum of all solves since the build, and fail
// them once the run is long enough (after a time that depends on the machine's speed and load).
double max_cpu_time(Ipopt::IpoptApplication& app, double limit, bool reuse);

}  // namespace tubeguard::engine::ipopt_mirror
