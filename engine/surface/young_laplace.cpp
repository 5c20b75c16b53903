// engine/surface/young_laplace.cpp: see young_laplace.hpp for the formulas.
#include "engine/surface/young_laplace.hpp"

#include <algorithm>
#include <cmath>

#include "engine/operators.hpp"

namespace mps {

void YoungLaplaceJump::init(const Kernel& kernel, double l0, double re_n, double re_g, double n0) {
    kernel_ = &kernel;
    l0_ = l0;
    re_n_ = re_n;
    re_g_ = re_g;
    n0_ = n0;
    const int m = static_cast<int>(std::ceil(re_n / l0)) + 1;
    double mf = 0;
    for (int a = -m; a <= m; ++a)
        for (int c = -m; c < 0; ++c) {
            const double r2 = l0 * l0 * double(a * a + c * c);
            const double q = 1 - r2 / (re_n * re_n);
            if (q > 0) mf += c * l0 / std::sqrt(r2) * q * q;
        }
    m_fit_flat_ = std::abs(mf);
    depth_ratio_.clear();
    for (int k = 0; k <= m; ++k) {
        double nk = 0;
        for (int a = -m; a <= m; ++a)
            for (int c = -m; c <= k; ++c) {
                if (a == 0 && c == 0) continue;
                const double r = l0 * std::sqrt(double(a * a + c * c));
                if (r < re_n) nk += kernel.weight(r, re_n);
            }
        depth_ratio_.push_back(nk / n0);
    }
}

void YoungLaplaceJump::compute(const Particles& P, const std::vector<std::uint8_t>& active,
                               const NeighborGrid& grid, double sigma, int threads,
                               std::vector<double>& jump, std::vector<std::uint8_t>& outer) const {
    const long n = static_cast<long>(P.size());
    jump.assign(n, 0.0);
    const Stencil grad{P.x, P.z, grid, *kernel_, re_g_};
    const Stencil wide{P.x, P.z, grid, *kernel_, re_n_};
    auto water = [&](int j) { return P.kind[j] == Kind::Water && active[j] != 0; };
    auto fit_weight = [&](double r2) {  // finite at r = 0; the geometry is kernel-free
        const double q = 1 - r2 / (re_n_ * re_n_);
        return q * q;
    };
    std::vector<double> nx(n, 0.0), nz(n, 0.0), depth(n, 0.0);
    std::vector<std::uint8_t> has_normal(n, 0);
    const double n0 = n0_;
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!water(i)) continue;
        double mx = 0, mz = 0, ni = 0;
        for_each_neighbour(
            wide, i,
            [&](int, double dx, double dz, double r2) {
                const double r = std::sqrt(r2);
                mx += dx * fit_weight(r2) / r;
                mz += dz * fit_weight(r2) / r;
                ni += kernel_->w(r, re_n_);
            },
            water);
        const double len = std::hypot(mx, mz);
        if (len > 0.05 * m_fit_flat_) {  // a particle in the bulk has a balanced neighbourhood
            nx[i] = -mx / len;
            nz[i] = -mz / len;
            has_normal[i] = 1;
        }
        // Piecewise linear in n/n0 through the table, to 0 at n = 0.
        const double f = ni / n0;
        double h = (depth_ratio_.size() - 0.5) * l0_;
        if (f < depth_ratio_[0]) {
            h = 0.5 * l0_ * f / depth_ratio_[0];
        } else {
            for (size_t k = 1; k < depth_ratio_.size(); ++k)
                if (f < depth_ratio_[k]) {
                    const double q =
                        (f - depth_ratio_[k - 1]) / (depth_ratio_[k] - depth_ratio_[k - 1]);
                    h = (k - 0.5 + q) * l0_;
                    break;
                }
        }
        depth[i] = h;
    }
    auto on_surface = [&](int j) { return has_normal[j] && (P.flags[j] & kFreeSurface); };
    // The outermost layer: surface water with no water neighbour on the outer side of its
    // normal (within 60 degrees of it).
    outer.assign(n, 0);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!water(i) || !on_surface(i)) continue;
        bool covered = false;
        for_each_neighbour(
            grad, i,
            [&](int, double dx, double dz, double r2) {
                if (dx * nx[i] + dz * nz[i] > 0.5 * std::sqrt(r2)) covered = true;
            },
            water);
        outer[i] = !covered;
    }
    auto outer_only = [&](int j) { return outer[j] != 0; };
    std::vector<double> curv(n, 0.0), smooth(n, 0.0);
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!outer[i]) continue;
        const double tx = -nz[i], tz = nx[i];
        const double cx = P.x[i] + depth[i] * nx[i], cz = P.z[i] + depth[i] * nz[i];
        // Normal equations of the weighted fit, sums of q s^k (k = 0..4) and q h s^k;
        // i's own point is (0, 0) with weight 1 (the lists hold j != i only).
        double S[5] = {1, 0, 0, 0, 0}, H[3] = {0, 0, 0};
        for_each_neighbour(
            wide, i,
            [&](int j, double, double, double r2) {
                const double dx = P.x[j] + depth[j] * nx[j] - cx;
                const double dz = P.z[j] + depth[j] * nz[j] - cz;
                const double sj = (dx * tx + dz * tz) / l0_, hj = (dx * nx[i] + dz * nz[i]) / l0_;
                double sk = fit_weight(r2);
                for (int k = 0; k < 5; ++k) {
                    S[k] += sk;
                    if (k < 3) H[k] += sk * hj;
                    sk *= sj;
                }
            },
            on_surface);
        auto det3 = [](double a1, double a2, double a3, double b1, double b2, double b3, double c1,
                       double c2, double c3) {
            return a1 * (b2 * c3 - b3 * c2) - a2 * (b1 * c3 - b3 * c1) + a3 * (b1 * c2 - b2 * c1);
        };
        // [S0 S1 S2; S1 S2 S3; S2 S3 S4] (a b c) = (H0 H1 H2) by Cramer's rule.
        const double det = det3(S[0], S[1], S[2], S[1], S[2], S[3], S[2], S[3], S[4]);
        if (!(std::fabs(det) > 1e-9 * S[0] * S[2] * S[4])) continue;  // too few points
        const double bb = det3(S[0], H[0], S[2], S[1], H[1], S[3], S[2], H[2], S[4]) / det;
        const double cc = det3(S[0], S[1], H[0], S[1], S[2], H[1], S[2], S[3], H[2]) / det;
        // A particle surface cannot carry a radius of curvature below l0.
        curv[i] = std::clamp(-2 * cc / std::pow(1 + bb * bb, 1.5) / l0_, -1 / l0_, 1 / l0_);
    }
    for (int pass = 0; pass < kCurvaturePasses; ++pass) {
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
        for (long i = 0; i < n; ++i) {
            if (!outer[i]) continue;
            double sum = curv[i], wsum = 1;
            for_each_neighbour(
                wide, i,
                [&](int j, double, double, double r2) {
                    sum += fit_weight(r2) * curv[j];
                    wsum += fit_weight(r2);
                },
                outer_only);
            smooth[i] = sum / wsum;
        }
        std::swap(curv, smooth);
    }
#pragma omp parallel for schedule(dynamic, 256) num_threads(threads)
    for (long i = 0; i < n; ++i) {
        if (!is_fluid(P.kind[i]) || !active[i]) continue;
        if (outer[i]) {
            jump[i] = sigma * curv[i];
            continue;
        }
        // The nearest stretch of the outer layer: within re_g, else within re_n.
        double sum = 0, count = 0;
        for (const Stencil* st : {&grad, &wide}) {
            for_each_neighbour(
                *st, i,
                [&](int j, double, double, double) {
                    sum += curv[j];
                    count += 1;
                },
                outer_only);
            if (count > 0) break;
        }
        jump[i] = count > 0 ? sigma * sum / count : 0.0;
    }
}

}  // namespace mps
