// engine/pressure/jacobi_cg2.cpp: see jacobi_cg2.hpp.
#include "engine/pressure/jacobi_cg2.hpp"

#include "engine/pressure/row_team.hpp"

#include <cmath>
#include <string>

namespace mps {

SolveReport JacobiCg2::solve(const CsrMatrix& a, const std::array<const std::vector<double>*, 2>& b,
                             const std::array<std::vector<double>*, 2>& x) {
    SolveReport rep;
    const int n = a.rows;
    if (n == 0) {
        rep.ok = true;
        return rep;
    }
    inv_diag_.resize(n);
    for (int c = 0; c < 2; ++c) {
        r_[c].resize(n);
        z_[c].resize(n);
        p_[c].resize(n);
        q_[c].resize(n);
    }
    const int* rs = a.row_start.data();
    const int* col = a.col.data();
    const double* val = a.val.data();
    TeamSums sums(threads_, partial_);
    std::array<double, 2> bb_out{0, 0}, rr_out{0, 0};
    int it_out = 0;
    bool bad_out = false;
#pragma omp parallel num_threads(threads_)
    {
        RowTeam team(sums, n);
        const int lo = team.lo(), hi = team.hi();
        const double *b0 = b[0]->data(), *b1 = b[1]->data();
        double *x0 = x[0]->data(), *x1 = x[1]->data();
        double *r0 = r_[0].data(), *r1 = r_[1].data(), *z0 = z_[0].data(), *z1 = z_[1].data();
        double *p0 = p_[0].data(), *p1 = p_[1].data(), *q0 = q_[0].data(), *q1 = q_[1].data();
        double* dinv = inv_diag_.data();
        // r = b - A x, z = D^-1 r, p = z: slots 0-1 |b|^2, 2-3 |r|^2, 4-5 r.z, 6 bad.
        double s[7] = {0, 0, 0, 0, 0, 0, 0};
        for (int i = lo; i < hi; ++i) {
            double ax0 = 0, ax1 = 0, d = 0;
            for (int k = rs[i]; k < rs[i + 1]; ++k) {
                ax0 += val[k] * x0[col[k]];
                ax1 += val[k] * x1[col[k]];
                if (col[k] == i) d = val[k];
            }
            if (!(d > 0)) s[6] = 1;
            dinv[i] = d > 0 ? 1.0 / d : 1.0;
            r0[i] = b0[i] - ax0;
            r1[i] = b1[i] - ax1;
            z0[i] = p0[i] = dinv[i] * r0[i];
            z1[i] = p1[i] = dinv[i] * r1[i];
            s[0] += b0[i] * b0[i];
            s[1] += b1[i] * b1[i];
            s[2] += r0[i] * r0[i];
            s[3] += r1[i] * r1[i];
            s[4] += r0[i] * z0[i];
            s[5] += r1[i] * z1[i];
        }
        for (int k = 0; k < 7; ++k) team.mine(k) = s[k];
        team.sync();
        double bb[2] = {team.total(0), team.total(1)}, rr[2] = {team.total(2), team.total(3)};
        double rz[2] = {team.total(4), team.total(5)};
        const bool bad = team.total(6) > 0;
        double target[2];
        for (int c = 0; c < 2; ++c) target[c] = tol_ * tol_ * (bb[c] > 0 ? bb[c] : 1.0);
        int it = 0;
        team.sync();
        while (!bad && it < max_it_ && std::isfinite(rr[0] + rr[1]) &&
               (rr[0] > target[0] || rr[1] > target[1])) {
            const bool on0 = rr[0] > target[0], on1 = rr[1] > target[1];
            // q = A p; slots 0-1 p.q.
            double pq0 = 0, pq1 = 0;
            for (int i = lo; i < hi; ++i) {
                double s0 = 0, s1 = 0;
                for (int k = rs[i]; k < rs[i + 1]; ++k) {
                    s0 += val[k] * p0[col[k]];
                    s1 += val[k] * p1[col[k]];
                }
                q0[i] = s0;
                q1[i] = s1;
                pq0 += p0[i] * s0;
                pq1 += p1[i] * s1;
            }
            team.mine(0) = pq0;
            team.mine(1) = pq1;
            team.sync();
            const double alpha0 = on0 ? rz[0] / team.total(0) : 0.0;
            const double alpha1 = on1 ? rz[1] / team.total(1) : 0.0;
            // x, r, z; slots 2-3 |r|^2, 4-5 r.z.
            double t[4] = {0, 0, 0, 0};
            for (int i = lo; i < hi; ++i) {
                x0[i] += alpha0 * p0[i];
                x1[i] += alpha1 * p1[i];
                r0[i] -= alpha0 * q0[i];
                r1[i] -= alpha1 * q1[i];
                z0[i] = dinv[i] * r0[i];
                z1[i] = dinv[i] * r1[i];
                t[0] += r0[i] * r0[i];
                t[1] += r1[i] * r1[i];
                t[2] += r0[i] * z0[i];
                t[3] += r1[i] * z1[i];
            }
            for (int k = 0; k < 4; ++k) team.mine(2 + k) = t[k];
            team.sync();
            const double rz0 = team.total(4), rz1 = team.total(5);
            const double beta0 = on0 ? rz0 / rz[0] : 0.0, beta1 = on1 ? rz1 / rz[1] : 0.0;
            if (on0) rr[0] = team.total(2), rz[0] = rz0;
            if (on1) rr[1] = team.total(3), rz[1] = rz1;
            for (int i = lo; i < hi; ++i) {
                if (on0) p0[i] = z0[i] + beta0 * p0[i];
                if (on1) p1[i] = z1[i] + beta1 * p1[i];
            }
            ++it;
            team.sync();
        }
        if (team.first()) {
            bb_out = {bb[0], bb[1]};
            rr_out = {rr[0], rr[1]};
            it_out = it;
            bad_out = bad;
        }
    }
    rep.iterations = it_out;
    double worst = 0;
    bool ok = !bad_out;
    for (int c = 0; c < 2; ++c) {
        const double ref = bb_out[c] > 0 ? bb_out[c] : 1.0;
        worst = std::max(worst, std::sqrt(rr_out[c] / ref));
        ok = ok && std::isfinite(rr_out[c]) && rr_out[c] <= tol_ * tol_ * ref;
    }
    rep.residual = worst;
    rep.ok = ok;
    if (bad_out)
        rep.message = "the matrix has a non-positive diagonal";
    else if (!ok)
        rep.message = "conjugate gradients did not converge (residual " + std::to_string(worst) +
                      " after " + std::to_string(it_out) + " iterations)";
    return rep;
}

}  // namespace mps
