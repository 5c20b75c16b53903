// engine/pressure/pressure_solver.cpp: the PressureSolver implementations, on Eigen's
// conjugate gradients and on CHOLMOD through Eigen's CholmodSupport.
#include "pressure_solver.hpp"

#include <Eigen/CholmodSupport>
#include <Eigen/IterativeLinearSolvers>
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

// Conjugate gradients with a Jacobi preconditioner, started from the previous pressure.
class CgSolver final : public PressureSolver {
public:
    explicit CgSolver(const SolverSettings& s) : settings_(s) {}
    const char* name() const override { return "cg"; }

    SolveReport solve(const CsrMatrix& a, const std::vector<double>& b,
                      std::vector<double>& x) override {
        SolveReport r;
        if (a.rows == 0) { r.ok = true; return r; }
        const auto A = as_eigen(a);
        Eigen::Map<const Eigen::VectorXd> bv(b.data(), a.rows);
        Eigen::Map<Eigen::VectorXd> xv(x.data(), a.rows);
        cg_.setTolerance(settings_.tolerance);
        cg_.setMaxIterations(settings_.max_iterations);
        cg_.compute(A);
        if (cg_.info() != Eigen::Success) {
            r.message = "preconditioner failed";
            return r;
        }
        Eigen::VectorXd guess = xv;
        xv = cg_.solveWithGuess(bv, guess);
        r.iterations = static_cast<int>(cg_.iterations());
        r.residual = cg_.error();
        r.ok = cg_.info() == Eigen::Success && std::isfinite(r.residual);
        if (!r.ok)
            r.message = "conjugate gradients did not converge (residual " +
                        std::to_string(r.residual) + " after " +
                        std::to_string(r.iterations) + " iterations)";
        return r;
    }

private:
    SolverSettings settings_;
    // Jacobi preconditioning: measured faster here than Eigen's IncompleteCholesky,
    // whose factorisation each step costs more than the iterations it saves
    // (docs/performance.md). Row-major with Lower|Upper lets Eigen run the
    // matrix-vector products on every OpenMP thread.
    Eigen::ConjugateGradient<RowMatrix, Eigen::Lower | Eigen::Upper,
                             Eigen::DiagonalPreconditioner<double>>
        cg_;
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

std::unique_ptr<PressureSolver> make_pressure_solver(const SolverSettings& s, int) {
    switch (s.kind) {
        case SolverKind::Cholmod: return std::make_unique<CholmodSolver>();
        case SolverKind::ConjugateGradient: break;
    }
    return std::make_unique<CgSolver>(s);
}

}  // namespace mps
