// Robust kernels, one vocabulary for ICP's iteratively reweighted least squares (the weight
// w(r) = rho'(r) / r for a residual r and scale k, and the usual tuning constants) and the pose
// graph's loss functions (Ceres' HuberLoss, CauchyLoss, TukeyLoss of the same names).
#pragma once

#include <cmath>

namespace s2m {

enum class RobustKernel {
  kNone,    // plain least squares: w = 1
  kHuber,   // quadratic within k, linear beyond: w = min(1, k / |r|)
  kCauchy,  // w = 1 / (1 + (r / k)^2): large residuals fade but never reach 0
  kTukey,   // biweight: w = (1 - (r / k)^2)^2 within k, 0 beyond (hard redescending)
};

// IRLS weight of residual r at scale k > 0.
inline double robust_weight(RobustKernel kernel, double r, double k) {
  switch (kernel) {
    case RobustKernel::kNone:
      return 1.0;
    case RobustKernel::kHuber: {
      const double a = std::fabs(r);
      return a <= k ? 1.0 : k / a;
    }
    case RobustKernel::kCauchy: {
      const double u = r / k;
      return 1.0 / (1.0 + u * u);
    }
    case RobustKernel::kTukey: {
      const double u = r / k;
      if (u * u >= 1.0) return 0.0;
      const double v = 1.0 - u * u;
      return v * v;
    }
  }
  return 1.0;
}

// Scale multiple giving 95 % efficiency on Gaussian residuals of unit standard deviation: the
// adaptive kernel scale is this times the residuals' robust sigma (1.4826 x median |r|).
inline double kernel_tuning_constant(RobustKernel kernel) {
  switch (kernel) {
    case RobustKernel::kHuber:
      return 1.345;
    case RobustKernel::kCauchy:
      return 2.3849;
    case RobustKernel::kTukey:
      return 4.6851;
    case RobustKernel::kNone:
      break;
  }
  return 1.0;
}

}  // namespace s2m
