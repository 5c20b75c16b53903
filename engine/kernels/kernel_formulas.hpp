// engine/kernels/kernel_formulas.hpp: the six MPS weight functions KF1-KF6 and their
// derivatives as inline functions (engine layer), so that the stages' loops inline them
// through Kernel::weight (kernels.hpp) instead of calling through a pointer. The table of
// kernels.cpp points at the same functions. docs/method.md section 5 gives the table.
#pragma once

namespace mps::kernel_formulas {

// KF1, Koshizuka & Oka (1996): w = re/r - 1. Singular at r = 0.
inline double kf1(double r, double re) {
    return (r < re && r > 0) ? re / r - 1.0 : 0.0;
}
inline double kf1_d(double r, double re) {
    return (r < re && r > 0) ? -re / (r * r) : 0.0;
}
// Its 2-D Laplacian w'' + w'/r = re/r^3 (positive: the higher-order Laplacian's weight).
inline double kf1_lap(double r, double re) {
    return (r < re && r > 0) ? re / (r * r * r) : 0.0;
}

// KF2, second-order polynomial (quadratic spline):
// 2 - 4q^2 for q <= 1/2, 4(1 - q)^2 for 1/2 < q < 1.
inline double kf2(double r, double re) {
    const double q = r / re;
    if (q >= 1.0) return 0.0;
    return q <= 0.5 ? 2.0 - 4.0 * q * q : 4.0 * (1.0 - q) * (1.0 - q);
}
inline double kf2_d(double r, double re) {
    const double q = r / re;
    if (q >= 1.0) return 0.0;
    return (q <= 0.5 ? -8.0 * q : -8.0 * (1.0 - q)) / re;
}

// KF3, modified rational: re/r + r/re - 2. Singular at r = 0.
inline double kf3(double r, double re) {
    return (r < re && r > 0) ? re / r + r / re - 2.0 : 0.0;
}
inline double kf3_d(double r, double re) {
    return (r < re && r > 0) ? -re / (r * r) + 1.0 / re : 0.0;
}
// Its 2-D Laplacian w'' + w'/r = re/r^3 + 1/(r re) (positive).
inline double kf3_lap(double r, double re) {
    return (r < re && r > 0) ? re / (r * r * r) + 1.0 / (r * re) : 0.0;
}

// KF4, third-order polynomial (Shakibaeinia & Jin 2010): (1 - q)^3.
inline double kf4(double r, double re) {
    const double q = r / re;
    return q < 1.0 ? (1.0 - q) * (1.0 - q) * (1.0 - q) : 0.0;
}
inline double kf4_d(double r, double re) {
    const double q = r / re;
    return q < 1.0 ? -3.0 * (1.0 - q) * (1.0 - q) / re : 0.0;
}

// KF5, quartic spline (Belytschko et al. 1996): 1 - 6q^2 + 8q^3 - 3q^4.
inline double kf5(double r, double re) {
    const double q = r / re;
    return q < 1.0 ? 1.0 - 6.0 * q * q + 8.0 * q * q * q - 3.0 * q * q * q * q : 0.0;
}
inline double kf5_d(double r, double re) {
    const double q = r / re;
    return q < 1.0 ? (-12.0 * q + 24.0 * q * q - 12.0 * q * q * q) / re : 0.0;
}

// KF6, cubic B-spline (Belytschko et al. 1996):
// 2/3 - 4q^2 + 4q^3 for q <= 1/2, 4/3 - 4q + 4q^2 - (4/3)q^3 for 1/2 < q < 1.
inline double kf6(double r, double re) {
    const double q = r / re;
    if (q >= 1.0) return 0.0;
    if (q <= 0.5) return 2.0 / 3.0 - 4.0 * q * q + 4.0 * q * q * q;
    return 4.0 / 3.0 - 4.0 * q + 4.0 * q * q - 4.0 / 3.0 * q * q * q;
}
inline double kf6_d(double r, double re) {
    const double q = r / re;
    if (q >= 1.0) return 0.0;
    if (q <= 0.5) return (-8.0 * q + 12.0 * q * q) / re;
    return (-4.0 + 8.0 * q - 4.0 * q * q) / re;
}

}  // namespace mps::kernel_formulas
