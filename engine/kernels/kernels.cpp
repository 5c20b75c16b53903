// engine/kernels/kernels.cpp: the kernel table (see kernels.hpp).
#include "engine/kernels/kernels.hpp"

#include "engine/kernels/kernel_formulas.hpp"

#include <cmath>

namespace mps {
using namespace kernel_formulas;

const std::vector<Kernel>& kernels() {
    static const std::vector<Kernel> table = {
        {"KF1", "Koshizuka rational", "Koshizuka & Oka 1996", kf1, kf1_d, true, 1, kf1_lap},
        {"KF2", "second-order polynomial (quadratic spline)", "Ataie-Ashtiani & Farhadi 2006", kf2,
         kf2_d, false, 2, nullptr},
        {"KF3", "modified rational", "Ataie-Ashtiani & Farhadi 2006", kf3, kf3_d, true, 3, kf3_lap},
        {"KF4", "third-order polynomial", "Shakibaeinia & Jin 2010", kf4, kf4_d, false, 4, nullptr},
        {"KF5", "quartic spline", "Belytschko et al. 1996", kf5, kf5_d, false, 5, nullptr},
        {"KF6", "cubic B-spline", "Belytschko et al. 1996", kf6, kf6_d, false, 6, nullptr},
    };
    return table;
}

const Kernel* find_kernel(const std::string& id) {
    for (const Kernel& k : kernels())
        if (id == k.id) return &k;
    return nullptr;
}

std::string kernel_ids() {
    std::string s;
    for (const Kernel& k : kernels()) {
        if (!s.empty()) s += ", ";
        s += k.id;
    }
    return s;
}

LatticeSums lattice_sums(const Kernel& k, double re, double l0, int dimension) {
    const int m = static_cast<int>(std::ceil(re / l0)) + 1;
    double sum_w = 0, sum_wr2 = 0, sum_r2_lap = 0;
    const int mz = dimension >= 3 ? m : 0;
    for (int i = -m; i <= m; ++i)
        for (int j = -m; j <= m; ++j)
            for (int kk = -mz; kk <= mz; ++kk) {
                if (i == 0 && j == 0 && kk == 0) continue;
                const double r = l0 * std::sqrt(double(i * i + j * j + kk * kk));
                const double w = k.w(r, re);
                sum_w += w;
                sum_wr2 += w * r * r;
                if (k.laplacian) sum_r2_lap += r * r * k.laplacian(r, re);
            }
    LatticeSums out;
    out.n0 = sum_w;
    out.lambda = sum_w > 0 ? sum_wr2 / sum_w : 0.0;
    out.r2_laplacian = sum_r2_lap;
    return out;
}

}  // namespace mps
