// tests/test_kernels.cpp: the kernel table against the reference lattice sums of
// docs/method.md section 5 and against the continuous integrals.
#include <catch2/catch.hpp>
#include <cmath>

#include "engine/kernels/kernels.hpp"

using namespace mps;

TEST_CASE("the six kernels are registered in id order", "[kernels]") {
    REQUIRE(kernels().size() == 6);
    for (int k = 0; k < 6; ++k) CHECK(kernels()[k].id == "KF" + std::to_string(k + 1));
    CHECK(find_kernel("KF7") == nullptr);
    CHECK(kernel_ids() == "KF1, KF2, KF3, KF4, KF5, KF6");
}

TEST_CASE("lattice n0 and lambda match the published reference values", "[kernels]") {
    struct Ref {
        const char* id;
        double re, n0, lambda;
    };
    const Ref refs[] = {{"KF1", 2.1, 6.539697, 1.388351},
                        {"KF6", 2.1, 0.952541, 1.196809},
                        {"KF1", 4.0, 35.609223, 3.707100}};
    for (const Ref& r : refs) {
        const LatticeSums s = lattice_sums(*find_kernel(r.id), r.re, 1.0);
        INFO(r.id << " re=" << r.re);
        CHECK(s.n0 == Approx(r.n0).epsilon(1e-6));
        CHECK(s.lambda == Approx(r.lambda).epsilon(1e-6));
    }
}

TEST_CASE("lattice sums scale with the spacing: n0 fixed, lambda as l0^2", "[kernels]") {
    for (const Kernel& k : kernels()) {
        const LatticeSums a = lattice_sums(k, 3.1, 1.0), b = lattice_sums(k, 3.1 * 0.01, 0.01);
        INFO(k.id);
        CHECK(b.n0 == Approx(a.n0).epsilon(1e-12));
        CHECK(b.lambda == Approx(a.lambda * 1e-4).epsilon(1e-12));
    }
}

// Brute-force quadrature in polar form: int w r^2 dA / int w dA over the disc of radius re.
static double continuous_lambda_over_re2(const Kernel& k) {
    const int n = 200000;
    double num = 0, den = 0;
    for (int i = 0; i < n; ++i) {
        const double r = (i + 0.5) / n;  // re = 1
        const double w = k.w(r, 1.0);
        num += w * r * r * r;
        den += w * r;
    }
    return num / den;
}

TEST_CASE("kernel shapes: support, values and derivatives", "[kernels]") {
    for (const Kernel& k : kernels()) {
        INFO(k.id);
        CHECK(k.w(1.0, 1.0) == 0.0);
        CHECK(k.w(1.5, 1.0) == 0.0);
        CHECK(k.w(0.999, 1.0) >= 0.0);
        CHECK(k.w(0.999, 1.0) < 1e-3 * k.w(0.2, 1.0) + 1e-6);  // vanishes at the edge
        // Decreasing, and dw/dr matches a central difference.
        for (double r = 0.05; r < 0.95; r += 0.05) {
            CHECK(k.w(r + 0.01, 1.0) < k.w(r, 1.0));
            const double h = 1e-6;
            const double fd = (k.w(r + h, 1.0) - k.w(r - h, 1.0)) / (2 * h);
            CHECK(k.dwdr(r, 1.0) == Approx(fd).epsilon(1e-5).margin(1e-6));
        }
    }
    // Continuous lambda / re^2: 1/6 for KF1, 31/196 for KF6 (docs/method.md section 5).
    CHECK(continuous_lambda_over_re2(*find_kernel("KF1")) == Approx(1.0 / 6).epsilon(1e-4));
    CHECK(continuous_lambda_over_re2(*find_kernel("KF6")) == Approx(31.0 / 196).epsilon(1e-4));
    // The smooth kernels are continuous at q = 1/2 where they change branch.
    for (const char* id : {"KF2", "KF6"}) {
        const Kernel& k = *find_kernel(id);
        CHECK(k.w(0.5 - 1e-9, 1.0) == Approx(k.w(0.5 + 1e-9, 1.0)).epsilon(1e-6));
    }
}

TEST_CASE("the higher-order Laplacian's weight is the kernel's 2-D Laplacian", "[kernels]") {
    // Oracle: w'' + w'/r by central differences of w, and for a quadratic field on the
    // lattice, c sum_j (phi_j - phi_i) lap w = lap phi = 2d (c = 2d / sum r^2 lap w).
    for (const Kernel& k : kernels()) {
        INFO(k.id);
        CHECK((k.laplacian != nullptr) == k.singular);  // positive only for KF1 and KF3
        if (!k.laplacian) {
            CHECK(k.laplacian2d(0.5, 1.0) == 0.0);
            continue;
        }
        for (double r = 0.1; r < 0.95; r += 0.05) {
            const double h = 1e-4;
            const double d2 = (k.w(r + h, 1.0) - 2 * k.w(r, 1.0) + k.w(r - h, 1.0)) / (h * h);
            const double fd = d2 + k.dwdr(r, 1.0) / r;
            CHECK(k.laplacian(r, 1.0) == Approx(fd).epsilon(1e-5));
            CHECK(k.laplacian2d(r, 1.0) == k.laplacian(r, 1.0));
            CHECK(k.laplacian(r, 1.0) > 0);
        }
        CHECK(k.laplacian(1.0, 1.0) == 0.0);
        const double l0 = 0.01, re = 3.1 * l0;
        const LatticeSums s = lattice_sums(k, re, l0);
        REQUIRE(s.r2_laplacian > 0);
        // phi = (x - 0.3 l0)^2 + z^2 about a particle at (0, 0): sum over the lattice.
        double sum = 0;
        for (int a = -4; a <= 4; ++a)
            for (int c = -4; c <= 4; ++c) {
                if (a == 0 && c == 0) continue;
                const double x = a * l0, z = c * l0, r = std::hypot(x, z);
                auto phi = [&](double px, double pz) {
                    return (px - 0.3 * l0) * (px - 0.3 * l0) + pz * pz;
                };
                sum += (phi(x, z) - phi(0, 0)) * k.laplacian2d(r, re);
            }
        CHECK(2.0 * 2 / s.r2_laplacian * sum == Approx(4.0).epsilon(1e-9));
    }
}
