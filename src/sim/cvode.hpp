#pragma once
// RAII wrapper of one CVODE solver (BDF, dense linear solver) for one run: created once,
// restarted with CVodeReInit. Private to src/sim.
#include <cvode/cvode.h>
#include <fmt/format.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include <Eigen/Core>

#include "vsfc/sim/simulator.hpp"
#include "vsfc/util/errors.hpp"

static_assert(SUNDIALS_VERSION_MAJOR == 6, "vsfc is written against the SUNDIALS 6 API");

namespace vsfc {

/// Silences CVODE's own printing; failures are reported through return codes with context.
inline void cvode_quiet_errors(int, const char*, const char*, char*, void*) {}

/// One CVODE solver for one run: created once, restarted with CVodeReInit (RAII).
/// CVODE steps allowed in one call (one position period, or one output period of the continuous
/// model).
inline constexpr long kMaxStepsPerCall = 20000;

class Cvode {
 public:
  Cvode(void* user, CVRhsFn rhs, CVRootFn roots, int nroots, const Eigen::VectorXd& y0,
        const Eigen::VectorXd& abstol, double rtol, CVLsJacFn jac)
      : n_(static_cast<sunindextype>(y0.size())) {
    SUNContext_Create(nullptr, &ctx_);
    y_ = N_VNew_Serial(n_, ctx_);
    atol_ = N_VNew_Serial(n_, ctx_);
    for (sunindextype i = 0; i < n_; ++i) {
      NV_Ith_S(y_, i) = y0[i];
      NV_Ith_S(atol_, i) = abstol[i];
    }
    mem_ = CVodeCreate(CV_BDF, ctx_);
    check(CVodeInit(mem_, rhs, 0.0, y_), "CVodeInit");
    check(CVodeSVtolerances(mem_, rtol, atol_), "CVodeSVtolerances");
    A_ = SUNDenseMatrix(n_, n_, ctx_);
    LS_ = SUNLinSol_Dense(y_, A_, ctx_);
    check(CVodeSetLinearSolver(mem_, LS_, A_), "CVodeSetLinearSolver");
    if (jac) check(CVodeSetJacFn(mem_, jac), "CVodeSetJacFn");
    check(CVodeSetUserData(mem_, user), "CVodeSetUserData");
    check(CVodeRootInit(mem_, nroots, roots), "CVodeRootInit");
    CVodeSetNoInactiveRootWarn(mem_);
    // Normal runs take 2-4 steps per position period; a case whose gains or stiffness need
    // thousands is not integrable in useful time: CVODE stops with CV_TOO_MUCH_WORK, reported
    // as a runtime failure, instead of crawling for hours.
    CVodeSetMaxNumSteps(mem_, kMaxStepsPerCall);
    CVodeSetErrHandlerFn(mem_, cvode_quiet_errors, nullptr);
    dky_ = N_VClone(y_);  // dense-output buffer, allocated once
  }
  ~Cvode() {
    CVodeFree(&mem_);
    SUNLinSolFree(LS_);
    SUNMatDestroy(A_);
    if (dky_) N_VDestroy(dky_);
    N_VDestroy(atol_);
    N_VDestroy(y_);
    SUNContext_Free(&ctx_);
  }
  Cvode(const Cvode&) = delete;
  Cvode& operator=(const Cvode&) = delete;

  double* y() { return N_VGetArrayPointer(y_); }
  /// dy/dt at t from the dense output of the last step (valid within it); null if unavailable.
  const double* derivative(double t) {
    if (!dky_) dky_ = N_VClone(y_);
    return CVodeGetDky(mem_, t, 1, dky_) == CV_SUCCESS ? N_VGetArrayPointer(dky_) : nullptr;
  }
  N_Vector vec() { return y_; }
  void* mem() { return mem_; }

  /// Adds the solver's counters to `c` (CVodeReInit resets them).
  void harvest(CvodeCounters& c) {
    long v = 0;
    CVodeGetNumSteps(mem_, &v);
    c.steps += v;
    CVodeGetNumRhsEvals(mem_, &v);
    c.rhs_evals += v;
    CVodeGetNumJacEvals(mem_, &v);
    c.jac_evals += v;
    CVodeGetNumLinRhsEvals(mem_, &v);
    c.rhs_evals += v;
  }
  void reinit(double t, CvodeCounters& c) {
    harvest(c);
    check(CVodeReInit(mem_, t, y_), "CVodeReInit");
    ++c.reinits;
  }

 private:
  static void check(int flag, const char* what) {
    if (flag < 0)
      throw RuntimeFailure(fmt::format("{} failed: {}", what, CVodeGetReturnFlagName(flag)));
  }
  sunindextype n_;
  SUNContext ctx_ = nullptr;
  N_Vector y_ = nullptr, atol_ = nullptr, dky_ = nullptr;
  void* mem_ = nullptr;
  SUNMatrix A_ = nullptr;
  SUNLinearSolver LS_ = nullptr;
};

}  // namespace vsfc
