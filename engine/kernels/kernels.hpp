// engine/kernels/kernels.hpp: the six MPS weight functions KF1-KF6 as data (engine layer).
//
// Each kernel is w(r) with support re, w = 0 for r >= re; q = r / re. The family is the
// one compared by Ataie-Ashtiani & Farhadi (2006, Fluid Dyn. Res. 38:241); docs/method.md
// section 5 gives the table, restated in kernels.cpp beside each formula.
#pragma once

#include <string>
#include <vector>

#include "engine/kernels/kernel_formulas.hpp"

namespace mps {

struct Kernel {
    const char* id;                       // "KF1" ... "KF6"
    const char* name;                     // what the literature calls it
    const char* source;                   // where it comes from
    double (*w)(double r, double re);     // weight, 0 for r >= re
    double (*dwdr)(double r, double re);  // derivative dw/dr, 0 for r >= re
    bool singular;                        // w -> infinity as r -> 0 (the rational kernels)
    int number;                           // 1 ... 6: the N of KFN
    // The 2-D Laplacian of w, w'' + w'/r, for the higher-order Laplacian (Khayyer & Gotoh
    // 2010); null for the smooth kernels, whose Laplacian is negative near r = 0 (it would
    // couple close pairs with the wrong sign).
    double (*laplacian)(double r, double re);
    // w(r, re), the same function as w but inlined into the caller's loop: a switch that
    // takes the same branch for every pair of a run (perfectly predicted) instead of an
    // indirect call the compiler cannot see through.
    double weight(double r, double re) const {
        switch (number) {
        case 1: return kernel_formulas::kf1(r, re);
        case 2: return kernel_formulas::kf2(r, re);
        case 3: return kernel_formulas::kf3(r, re);
        case 4: return kernel_formulas::kf4(r, re);
        case 5: return kernel_formulas::kf5(r, re);
        default: return kernel_formulas::kf6(r, re);
        }
    }
    // laplacian(r, re) inlined the same way; 0 for a kernel without one.
    double laplacian2d(double r, double re) const {
        switch (number) {
        case 1: return kernel_formulas::kf1_lap(r, re);
        case 3: return kernel_formulas::kf3_lap(r, re);
        default: return 0.0;
        }
    }
};

// The registry: every kernel the engine knows, in id order.
const std::vector<Kernel>& kernels();
// The kernel with that id, or null.
const Kernel* find_kernel(const std::string& id);
// "KF1, KF2, ..." for error messages.
std::string kernel_ids();

// Lattice constants (docs/method.md section 4) of a 2-D square lattice of spacing l0 for
// kernel k at radius re (m): n0 = sum_{j != i} w(r_ij) and
// lambda = sum w r^2 / sum w, both over the neighbours of one interior particle, and
// (kernels with a Laplacian) sum r^2 lap w, which normalises the higher-order Laplacian.
struct LatticeSums {
    double n0 = 0;
    double lambda = 0;
    double r2_laplacian = 0;
};
LatticeSums lattice_sums(const Kernel& k, double re, double l0, int dimension = 2);

}  // namespace mps
