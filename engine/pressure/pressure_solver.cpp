// engine/pressure/pressure_solver.cpp: the PressureSolver implementations, on Eigen's
// conjugate gradients and on CHOLMOD through Eigen's CholmodSupport.
#include "pressure_solver.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>
#include <cmath>

namespace mps {
namespace {

using RowMatrix = Eigen::SparseMatrix<double, Eigen::RowMajor, int>;
using ColMatrix = Eigen::SparseMatrix<double, Eigen::ColMajor, int>;

Eigen::Map<const RowMatrix> as_eigen(const CsrMatrix& a) {
    return Eigen::Map<const RowMatrix>(a.rows, a.rows, static_cast<int>(a.val.size()),
                                       a.row_start.data(), a.col.data(), a.val.data());
}

double relative_residual(const CsrMatrix& a, const Eigen::VectorXd& b,
                         const Eigen::VectorXd& x) {
    const double nb = b.norm();
    if (nb == 0) return (as_eigen(a) * x).norm();
    return (b - as_eigen(a) * x).norm() / nb;
}

// Conjugate gradients with a Jacobi preconditioner, started from the previous pressure,
// in one OpenMP parallel region: each iteration is two passes over the rows (the
// matrix-vector product fused with its dot product, then the vector updates fused with
// the next residual norms). Measured against Eigen's ConjugateGradient in
// docs/performance.md; Eigen's IncompleteCholesky cost more per step to set up than it
// saved in iterations on these matrices, which change every step.
class CgSolver final : public PressureSolver {
public:
    CgSolver(const SolverSettings& s, int threads) : settings_(s), threads_(threads) {}
    const char* name() const override { return "cg"; }

    SolveReport solve(const CsrMatrix& a, const std::vector<double>& b,
                      std::vector<double>& x) override {
        SolveReport rep;
        const int n = a.rows;
        if (n == 0) { rep.ok = true; return rep; }
        inv_diag_.resize(n); r_.resize(n); z_.resize(n); p_.resize(n); q_.resize(n);
        const int* rs = a.row_start.data();
        const int* col = a.col.data();
        const double* val = a.val.data();
        const double tol = settings_.tolerance;
        const int max_it = settings_.max_iterations;
        double bb = 0, rz = 0, rr = 0;
        double pq = 0, rz_new = 0, rr_new = 0;  // shared: reduced inside the region
        int it = 0;
        bool bad_diagonal = false;
        // Fewer than a few thousand unknowns: one thread beats the barriers' cost.
        const int threads = n >= 4000 ? threads_ : 1;
#pragma omp parallel num_threads(threads)
        {
            // r = b - A x, z = D^-1 r, p = z.
#pragma omp for schedule(static) reduction(+ : bb, rz, rr) reduction(|| : bad_diagonal)
            for (int i = 0; i < n; ++i) {
                double ax = 0, d = 0;
                for (int k = rs[i]; k < rs[i + 1]; ++k) {
                    ax += val[k] * x[col[k]];
                    if (col[k] == i) d = val[k];
                }
                bad_diagonal = bad_diagonal || !(d > 0);
                inv_diag_[i] = d > 0 ? 1.0 / d : 1.0;
                r_[i] = b[i] - ax;
                z_[i] = inv_diag_[i] * r_[i];
                p_[i] = z_[i];
                bb += b[i] * b[i];
                rz += r_[i] * z_[i];
                rr += r_[i] * r_[i];
            }
            const double target2 = tol * tol * (bb > 0 ? bb : 1.0);
            while (rr > target2 && it < max_it && std::isfinite(rr) && !bad_diagonal) {
#pragma omp single
                {
                    pq = 0;
                    rz_new = 0;
                    rr_new = 0;
                }
#pragma omp for schedule(static) reduction(+ : pq)
                for (int i = 0; i < n; ++i) {
                    double s = 0;
                    for (int k = rs[i]; k < rs[i + 1]; ++k) s += val[k] * p_[col[k]];
                    q_[i] = s;
                    pq += p_[i] * s;
                }
                const double alpha = rz / pq;
#pragma omp for schedule(static) reduction(+ : rz_new, rr_new)
                for (int i = 0; i < n; ++i) {
                    x[i] += alpha * p_[i];
                    r_[i] -= alpha * q_[i];
                    z_[i] = inv_diag_[i] * r_[i];
                    rz_new += r_[i] * z_[i];
                    rr_new += r_[i] * r_[i];
                }
                const double beta = rz_new / rz;
#pragma omp for schedule(static)
                for (int i = 0; i < n; ++i) p_[i] = z_[i] + beta * p_[i];
#pragma omp single
                {
                    rz = rz_new;
                    rr = rr_new;
                    ++it;
                }
            }
        }
        rep.iterations = it;
        rep.residual = std::sqrt(rr / (bb > 0 ? bb : 1.0));
        rep.ok = !bad_diagonal && std::isfinite(rr) && rr <= tol * tol * (bb > 0 ? bb : 1.0);
        if (bad_diagonal) rep.message = "the matrix has a non-positive diagonal";
        else if (!rep.ok)
            rep.message = "conjugate gradients did not converge (residual " +
                          std::to_string(rep.residual) + " after " + std::to_string(it) +
                          " iterations)";
        return rep;
    }

private:
    SolverSettings settings_;
    int threads_;
    std::vector<double> inv_diag_, r_, z_, p_, q_;
};

// A direct solve: CHOLMOD's supernodal LL^T, the symbolic analysis redone each step
// because the pattern follows the particles.
class CholmodSolver final : public PressureSolver {
public:
    const char* name() const override { return "cholmod"; }
    SolveReport solve(const CsrMatrix& a, const std::vector<double>& b,
                      std::vector<double>& x) override {
        SolveReport r;
        if (a.rows == 0) { r.ok = true; return r; }
        // A symmetric CSR matrix read as CSC is the same matrix.
        Eigen::Map<const ColMatrix> A(a.rows, a.rows, static_cast<int>(a.val.size()),
                                      a.row_start.data(), a.col.data(), a.val.data());
        if (!configured_) {
            // AMD alone: trying METIS as well (CHOLMOD's default) costs more than it saves
            // on these small 2-D matrices.
            llt_.cholmod().nmethods = 1;
            llt_.cholmod().method[0].ordering = CHOLMOD_AMD;
            llt_.cholmod().postorder = 1;
            configured_ = true;
        }
        llt_.compute(A);
        if (llt_.info() != Eigen::Success) {
            r.message = "CHOLMOD factorisation failed (matrix not positive definite?)";
            return r;
        }
        Eigen::Map<const Eigen::VectorXd> bv(b.data(), a.rows);
        Eigen::Map<Eigen::VectorXd> xv(x.data(), a.rows);
        xv = llt_.solve(bv);
        r.iterations = 1;
        r.residual = relative_residual(a, bv, xv);
        r.ok = llt_.info() == Eigen::Success && std::isfinite(r.residual);
        if (!r.ok) r.message = "CHOLMOD solve failed";
        return r;
    }

private:
    Eigen::CholmodSupernodalLLT<ColMatrix, Eigen::Lower> llt_;
    bool configured_ = false;
};

}  // namespace

std::unique_ptr<PressureSolver> make_pressure_solver(const SolverSettings& s, int threads) {
    switch (s.kind) {
        case SolverKind::Cholmod: return std::make_unique<CholmodSolver>();
        case SolverKind::ConjugateGradient: break;
    }
    return std::make_unique<CgSolver>(s, threads);
}

}  // namespace mps
