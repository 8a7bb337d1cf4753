// SPDX-License-Identifier: MIT
// Stability on stiff and extreme cases (docs/stability.md). Each case is a unit cube of six
// well-shaped tets with extreme elements glued to its boundary, in a material from the corners
// of the range E ∈ [1 kPa, 200 GPa], ν ∈ [0.3, 0.499], ρ ∈ [0.05, 10⁴] kg/m³, baked at the
// step of the cube's own elements (so every extreme element is above the limit). For each:
//   - the filtered model runs 10⁵ steps (10⁴ under the sanitizers) from random velocities with
//     bounded energy. With linear forces, where the spectral bound below implies it, kinetic +
//     elastic stays below 1 / (1 − safety²) = 5.3 × the initial energy (symplectic Euler's
//     energy oscillation for a mode at safety × c) and does not grow (its maximum over the
//     second half of the run is at most 1.5 × that over the first). With the runtime's default
//     corotational forces the run must complete without the runtime's health check firing
//     (100 × the initial energy); its growth is reported, not asserted (docs/stability.md);
//   - Spectra's Lanczos estimate of λmax(M⁻¹K') over the whole model is ≤ (c/Δt)²;
//   - the unfiltered model at the same Δt has λmax(M⁻¹K) > (c/Δt)² and diverges (the runtime
//     reports energy_blow_up or non_finite), the step at which it does is reported.
// STAB_STABILITY_TABLE=<file> writes the Markdown table of docs/stability.md.

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bench_core.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/generate.hpp"
#include "stab/bake/validate.hpp"
#include "stab/core/stability.hpp"
#include "stab/element/element.hpp"
#include "stab/runtime/simulation.hpp"

#include "sanitizers.hpp"

namespace {

using namespace stab;
using Point = std::array<double, 3>;

constexpr std::int64_t filtered_steps = test::sanitized ? 10000 : 100000;  // the sanitizers run ~10x slower

element::Corners corners(const TetMesh& m, const std::array<std::int32_t, 4>& t) {
    element::Corners x;
    for (int k = 0; k < 4; ++k)
        for (int d = 0; d < 3; ++d)
            x(d, k) = m.points[static_cast<std::size_t>(t[static_cast<std::size_t>(k)])]
                              [static_cast<std::size_t>(d)];
    return x;
}

/// Append a tet, oriented positively.
void add_tet(TetMesh& m, std::array<std::int32_t, 4> t) {
    if (element::signed_volume(corners(m, t)) < 0)
        std::swap(t[2], t[3]);
    m.tets.push_back(t);
}

std::int32_t add_point(TetMesh& m, Point p) {
    m.points.push_back(p);
    return static_cast<std::int32_t>(m.points.size() - 1);
}

Point sub(Point a, Point b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
Point add(Point a, Point b, double s = 1) { return {a[0] + s * b[0], a[1] + s * b[1], a[2] + s * b[2]}; }
double dot(Point a, Point b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

/// A boundary face of the cube: its three nodes (the right angle at b) and outward unit normal.
struct Face {
    std::int32_t a, b, c;
    Point normal;
};

/// The boundary faces of `m` on the planes of the unit cube, in a fixed order.
std::vector<Face> cube_boundary(const TetMesh& m) {
    std::map<std::array<std::int32_t, 3>, int> count;
    for (const auto& t : m.tets)
        for (int i = 0; i < 4; ++i) {
            std::array<std::int32_t, 3> f;
            int n = 0;
            for (int k = 0; k < 4; ++k)
                if (k != i)
                    f[static_cast<std::size_t>(n++)] = t[static_cast<std::size_t>(k)];
            std::sort(f.begin(), f.end());
            ++count[f];
        }
    std::vector<Face> faces;
    for (const auto& [f, n] : count) {
        if (n != 1)
            continue;
        for (int axis = 0; axis < 3; ++axis)
            for (const double side : {0.0, 1.0}) {
                if (std::all_of(f.begin(), f.end(), [&](auto v) {
                        return m.points[std::size_t(v)][std::size_t(axis)] == side;
                    })) {
                    Face face{f[0], f[1], f[2], {0, 0, 0}};
                    face.normal[std::size_t(axis)] = side == 0 ? -1 : 1;
                    // put the right angle at b
                    for (int r = 0; r < 3; ++r) {
                        const Point pa = m.points[std::size_t(face.a)], pb = m.points[std::size_t(face.b)],
                                    pc = m.points[std::size_t(face.c)];
                        if (std::abs(dot(sub(pa, pb), sub(pc, pb))) < 1e-12)
                            break;
                        std::swap(face.a, face.b);
                        std::swap(face.b, face.c);
                    }
                    faces.push_back(face);
                }
            }
    }
    return faces;
}

/// A cap on `f`: apex above the face's centroid at the height that makes the largest dihedral
/// angle 179.99°.
void add_cap(TetMesh& m, const Face& f) {
    const Point centroid = {
        (m.points[std::size_t(f.a)][0] + m.points[std::size_t(f.b)][0] + m.points[std::size_t(f.c)][0]) / 3,
        (m.points[std::size_t(f.a)][1] + m.points[std::size_t(f.b)][1] + m.points[std::size_t(f.c)][1]) / 3,
        (m.points[std::size_t(f.a)][2] + m.points[std::size_t(f.b)][2] + m.points[std::size_t(f.c)][2]) / 3};
    const double target = (180.0 - 0.01) * M_PI / 180.0;
    double lo = 1e-12, hi = 0.1;  // apex height: the dihedral falls as it grows
    TetMesh probe = m;
    const auto p = add_point(probe, centroid);
    for (int it = 0; it < 200; ++it) {
        const double h = std::sqrt(lo * hi);
        probe.points[std::size_t(p)] = add(centroid, f.normal, h);
        const auto g = element::measure(corners(probe, {f.a, f.b, f.c, p}));
        (g.max_dihedral > target ? lo : hi) = h;
    }
    const auto q = add_point(m, add(centroid, f.normal, std::sqrt(lo * hi)));
    add_tet(m, {f.a, f.b, f.c, q});
}

/// A needle on `f`: apex 10⁻⁵ × the longest edge from corner a, outside: edge ratio 10⁻⁵.
void add_needle(TetMesh& m, const Face& f) {
    const double longest = std::sqrt(2.0);  // the face's hypotenuse a-c
    const Point pa = m.points[std::size_t(f.a)];
    const Point pb = m.points[std::size_t(f.b)];
    Point dir = add(sub(pb, pa), f.normal);  // along a-b and out of the cube
    const double n = std::sqrt(dot(dir, dir));
    const auto q = add_point(m, add(pa, dir, 1e-5 * longest / n));
    add_tet(m, {f.a, f.b, f.c, q});
}

/// A sliver on `f`: the fourth corner of the face's square, moved out by δ so that
/// V = 10⁻¹² × (longest edge)³.
void add_sliver(TetMesh& m, const Face& f) {
    const Point pa = m.points[std::size_t(f.a)], pb = m.points[std::size_t(f.b)],
                pc = m.points[std::size_t(f.c)];
    const Point corner = sub(add(pa, pc), pb);
    const double longest = std::sqrt(2.0);
    const double delta =
        6e-12 * longest * longest * longest;  // V = area · δ / 3 = δ / 6 on the unit right triangle
    const auto q = add_point(m, add(corner, f.normal, delta));
    add_tet(m, {f.a, f.b, f.c, q});
}

/// Four tets of edge 10⁻¹ .. 10⁻⁴ on four corners of the cube, pointing out of it.
void add_small_tets(TetMesh& m) {
    const std::array<Point, 4> cube_corner = {Point{0, 0, 0}, Point{1, 1, 0}, Point{1, 0, 1}, Point{0, 1, 1}};
    for (int k = 0; k < 4; ++k) {
        // STAB_STABILITY_TET=k keeps only the tet of edge 10^-(k+1) (for experiments).
        if (const char* only = std::getenv("STAB_STABILITY_TET"); only && std::atoi(only) != k)
            continue;
        const Point v = cube_corner[std::size_t(k)];
        std::int32_t shared = -1;
        for (std::size_t i = 0; i < m.points.size(); ++i)
            if (m.points[i] == v)
                shared = static_cast<std::int32_t>(i);
        const double s = std::pow(10.0, -(k + 1));
        std::array<std::int32_t, 4> t{shared, 0, 0, 0};
        for (int d = 0; d < 3; ++d) {
            Point p = v;
            p[std::size_t(d)] += v[std::size_t(d)] == 0 ? -s : s;
            t[std::size_t(d + 1)] = add_point(m, p);
        }
        add_tet(m, t);
    }
}

struct MeshCase {
    std::string name;
    TetMesh mesh;
    std::size_t well = 0;  ///< the first `well` tets are the cube's
};

std::vector<MeshCase> meshes() {
    const TetMesh cube = bake::cube_mesh(1, 1.0);
    const auto faces = cube_boundary(cube);
    std::vector<MeshCase> v;
    auto with = [&](std::string name, auto&& extend) {
        MeshCase c{std::move(name), cube, cube.tets.size()};
        extend(c.mesh);
        c.mesh.source = c.name;
        v.push_back(std::move(c));
    };
    with("cap 179.99°", [&](TetMesh& m) { add_cap(m, faces[0]); });
    with("needle 1e-5", [&](TetMesh& m) { add_needle(m, faces[2]); });
    with("sliver 1e-12", [&](TetMesh& m) { add_sliver(m, faces[4]); });
    with("sizes 1..1e-4", [&](TetMesh& m) { add_small_tets(m); });
    with("mixed", [&](TetMesh& m) {
        add_cap(m, faces[0]);
        add_needle(m, faces[2]);
        add_sliver(m, faces[4]);
        add_small_tets(m);
    });
    return v;
}

/// One run of the filtered model.
struct Run {
    std::int64_t steps = 0;
    runtime::StepStatus status = runtime::StepStatus::ok;
    double energy_ratio =
        0;  ///< max (kinetic + added kinetic + elastic) / initial (StepStats::added_kinetic_energy)
    double growth = 0;  ///< max over the second half / max over the first half
};

struct Outcome {
    double dt = 0, gain = 0;
    std::size_t filtered = 0;
    double lambda_ratio = 0;   ///< λmax(M⁻¹K') Δt² / c²
    Run linear, corotational;  ///< the paper's method (class constraints) with linear and corotational forces
    Run implicit_linear,
        implicit_corotational;               ///< the implicit treatment (the tools' default), the same two
    Run filter_linear, filter_corotational;  ///< the filter alone (treatment none), the same two
    /// Corotational with the runtime's default rotation (FilteredRotation::corners) above; these
    /// take it from the patch (FilteredRotation::patch)
    Run implicit_corotational_patch, filter_corotational_patch;
    Run implicit_own_rotation;  ///< implicit, corotational, each filtered element rotated by its own F
                                ///< (FilteredRotation::element)
    double unfiltered_lambda_ratio = 0;
    std::int64_t diverged_at = -1;  ///< step of the unfiltered run's failure, -1 if none
    runtime::StepStatus unfiltered_status = runtime::StepStatus::ok;
};

/// Random velocities (seeded), scaled so that the largest is `speed`.
std::vector<double> random_velocities(std::size_t nodes, double speed) {
    std::mt19937 rng(42);
    std::uniform_real_distribution<double> u(-1, 1);
    std::vector<double> v(3 * nodes);
    for (auto& x : v)
        x = speed * u(rng);
    return v;
}

Outcome run_case(const MeshCase& mc, const Material& mat) {
    Outcome o;
    TetMesh mesh = mc.mesh;
    bake::validate(mesh);
    // Δt: the step of the cube's own elements (their element bound), so that every extreme
    // element is above the limit.
    double well_omega2 = 0;
    for (std::size_t e = 0; e < mc.well; ++e)
        well_omega2 = std::max(well_omega2, element::omega2_bound(corners(mesh, mesh.tets[e]), mat));
    bake::Settings s;
    s.material = mat;
    s.safety = 0.9;
    s.dt = s.safety * 2.0 / std::sqrt(well_omega2);
    s.threads = 1;
    bake::Summary summary;
    stab::Model model = bake::bake(mesh, s, &summary);
    // STAB_STABILITY_MASS=1 runs the mass-scaling rival instead of the filtered model: the
    // unfiltered model with each element above the limit given corner mass (for experiments;
    // every variant then runs that one model, and the filter's assertions do not apply).
    if (std::getenv("STAB_STABILITY_MASS")) {
        model = bench::unfiltered(model);
        const double cs =
            s.safety * stability_radius(Integrator::symplectic_euler, 0.0, summary.dt) / summary.dt;
        const auto scaled = bench::scale_mass(model, cs * cs);
        std::printf("mass scaling: %zu elements, %.3g %% mass added\n", scaled.scaled_elements,
                    scaled.added_mass_percent);
    }
    o.dt = summary.dt;
    o.gain = summary.gain;
    o.filtered = summary.filtered_elements;
    const double c = stability_radius(Integrator::symplectic_euler, 0.0, o.dt);
    const double limit = (c / o.dt) * (c / o.dt);

    const auto lz = bench::global_lambda_max(model, {});
    o.lambda_ratio = lz.lambda_max / limit;
    const stab::Model plain = bench::unfiltered(model);
    o.unfiltered_lambda_ratio = bench::global_lambda_max(plain, {}).lambda_max / limit;

    // A speed that moves the cube's nodes by about 10⁻⁴ of its size in a period of its own
    // elements; the projection converged far below that (its default 10⁻⁴ relative tolerance
    // would leave violations as large as the motion and pump energy into it).
    // STAB_STABILITY_SPEED scales it (for experiments: docs/stability.md, the tets that hang by a node).
    const char* speed_env = std::getenv("STAB_STABILITY_SPEED");
    const double speed = 1e-4 * std::sqrt(well_omega2) * (speed_env ? std::atof(speed_env) : 1.0);
    const auto v0 = random_velocities(mesh.points.size(), speed);
    // The filtered model: linear forces (where λmax(M⁻¹K′) ≤ (c/Δt)² implies bounded energy),
    // then the runtime's default corotational forces; for the baked treatment (the paper's class
    // constraints) and for the implicit one, whose scheme keeps the energy with the added
    // inertia ½σΔt² vᵀΔK v bounded.
    using runtime::FilteredRotation;
    using runtime::FilteredTreatmentKind;
    // STAB_STABILITY_ROTATION=element (or patch, corners) replaces the runtime's default rotation
    // in the columns that run it (for experiments).
    const char* rotation_env = std::getenv("STAB_STABILITY_ROTATION");
    const std::string rotation_name = rotation_env ? rotation_env : "";
    const FilteredRotation standard = rotation_name == "element"   ? FilteredRotation::element
                                      : rotation_name == "patch"   ? FilteredRotation::patch
                                      : rotation_name == "corners" ? FilteredRotation::corners
                                                                   : runtime::Scene{}.filtered_rotation;
    struct Variant {
        FilteredTreatmentKind treatment;
        bool corotational;
        FilteredRotation rotation;
        Run* run;
    };
    const Variant variants[] = {
        {FilteredTreatmentKind::baked, false, standard, &o.linear},
        {FilteredTreatmentKind::baked, true, standard, &o.corotational},
        {FilteredTreatmentKind::implicit, false, standard, &o.implicit_linear},
        {FilteredTreatmentKind::implicit, true, standard, &o.implicit_corotational},
        {FilteredTreatmentKind::implicit, true, FilteredRotation::patch, &o.implicit_corotational_patch},
        {FilteredTreatmentKind::none, false, standard, &o.filter_linear},
        {FilteredTreatmentKind::none, true, standard, &o.filter_corotational},
        {FilteredTreatmentKind::none, true, FilteredRotation::patch, &o.filter_corotational_patch},
        {FilteredTreatmentKind::implicit, true, FilteredRotation::element, &o.implicit_own_rotation},
    };
    // STAB_STABILITY_SCHEME=backward (or trapezoidal, midpoint) replaces the implicit scheme.
    const char* scheme_env = std::getenv("STAB_STABILITY_SCHEME");
    const std::string scheme_name = scheme_env ? scheme_env : "";
    const runtime::ImplicitScheme scheme = scheme_name == "backward" ? runtime::ImplicitScheme::backward
                                           : scheme_name == "trapezoidal"
                                               ? runtime::ImplicitScheme::trapezoidal
                                           : scheme_name == "midpoint" ? runtime::ImplicitScheme::midpoint
                                                                       : runtime::ImplicitScheme::automatic;
    for (const Variant& variant : variants) {
        {
            runtime::Scene scene;
            scene.projection.tolerance = 1e-8;
            scene.implicit.scheme = scheme;
            // STAB_STABILITY_SOLVER=cholmod (or cg) and STAB_STABILITY_CG_TOLERANCE=t replace the
            // implicit treatment's solver and its CG's stop (for experiments).
            if (const char* solver = std::getenv("STAB_STABILITY_SOLVER"))
                scene.implicit.solver = std::string(solver) == "cholmod" ? runtime::ImplicitSolver::cholmod
                                        : std::string(solver) == "cg"    ? runtime::ImplicitSolver::cg
                                                                         : runtime::ImplicitSolver::automatic;
            if (const char* tolerance = std::getenv("STAB_STABILITY_CG_TOLERANCE"))
                scene.implicit.cg_tolerance = std::atof(tolerance);
            // STAB_STABILITY_PRECONDITIONER=capacitance (or rest-frame) replaces the CG's
            // block-Jacobi preconditioner, where the rotations allow it (not from the patch).
            if (const char* pre = std::getenv("STAB_STABILITY_PRECONDITIONER");
                pre && variant.rotation != runtime::FilteredRotation::patch)
                scene.implicit.preconditioner =
                    std::string(pre) == "capacitance"  ? runtime::ImplicitPreconditioner::capacitance
                    : std::string(pre) == "rest-frame" ? runtime::ImplicitPreconditioner::rest_frame
                                                       : runtime::ImplicitPreconditioner::block_jacobi;
            scene.corotational = variant.corotational;
            // STAB_STABILITY_ROTATION_ITERATIONS=n: rotation-extraction iterations per step (for
            // experiments).
            if (const char* iterations = std::getenv("STAB_STABILITY_ROTATION_ITERATIONS"))
                scene.rotation_iterations = std::atoi(iterations);
            scene.filtered_treatment = variant.treatment;
            scene.filtered_rotation = variant.rotation;
            auto created = runtime::Simulation::create(model, scene);
            EXPECT_TRUE(created.ok()) << created.error().message;
            if (!created.ok())
                return o;
            auto& sim = created.value();
            EXPECT_TRUE(sim.set_velocities(v0));
            const auto e0 = sim.energy();
            const double initial = e0.kinetic + e0.added_kinetic + e0.elastic;
            double peak[2] = {initial, 0};  // over the first and the second half of the run
            std::int64_t steps = 0;
            runtime::StepStatus status = runtime::StepStatus::ok;
            for (; steps < filtered_steps; ++steps) {
                status = sim.step();
                if (runtime::is_failure(status))
                    break;
                const auto& st = sim.last_step();
                double& p = peak[2 * steps < filtered_steps ? 0 : 1];
                p = std::max(p, st.kinetic_energy + st.added_kinetic_energy + st.elastic_energy);
                if (!std::isfinite(p))
                    break;
            }
            Run& r = *variant.run;
            r.steps = steps;
            r.status = status;
            r.energy_ratio = std::max(peak[0], peak[1]) / initial;
            r.growth = peak[1] / peak[0];
        }
    }
    {
        runtime::Scene scene;
        scene.force_dt = true;
        scene.dt = o.dt;
        auto created = runtime::Simulation::create(plain, scene);
        EXPECT_TRUE(created.ok()) << created.error().message;
        if (!created.ok())
            return o;
        auto& sim = created.value();
        EXPECT_TRUE(sim.set_velocities(v0));
        for (std::int64_t k = 0; k < filtered_steps; ++k) {
            o.unfiltered_status = sim.step();
            if (runtime::is_failure(o.unfiltered_status)) {
                o.diverged_at = k + 1;
                break;
            }
        }
    }
    return o;
}

std::string fmt(const char* f, double v) {
    char b[64];
    std::snprintf(b, sizeof b, f, v);
    return b;
}

// "max, growth", or the status and the step where the run stopped.
std::string run_cell(const Run& r) {
    if (r.steps == filtered_steps)
        return fmt("%.3f", r.energy_ratio) + ", " + fmt("%.2f", r.growth);
    return std::string(runtime::step_status_name(r.status)) + " at step " + std::to_string(r.steps + 1);
}

// The table of docs/stability.md, filled by the three parts below in their order (one process
// runs them in order when STAB_STABILITY_TABLE is set).
std::ostringstream& stability_table() {
    static std::ostringstream table = [] {
        std::ostringstream t;
        t << "| mesh | E (Pa) | ν | ρ (kg/m³) | Δt (s) | gain | filtered | λmax(M⁻¹K′)Δt²/c² | linear: "
             "energy max/initial, growth | "
             "corotational: energy max/initial, growth | implicit, linear | implicit, corotational | "
             "implicit, "
             "corotational, patch | filter alone, linear | filter alone, corotational | filter alone, "
             "corotational, patch | implicit, corotational, own rotation | unfiltered λmaxΔt²/c² | "
             "unfiltered diverges at step |\n"
          << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
        return t;
    }();
    return table;
}

// The cases of `meshes()` accepted by `take_mesh`, with E in `young` (the suite is split in
// three tests so that ctest runs them side by side).
void run_suite(bool (*take_mesh)(const std::string&), const std::vector<double>& young) {
    const std::vector<double> poisson = {0.3, 0.499}, density = {0.05, 1e4};
    const std::vector<double> all_young = {1e3, 2e11};
    // Symplectic Euler from rest positions, every mode at ωΔt ≤ 0.9 c: the energy peak is at most
    // 1/(1 − 0.9) of the initial energy (docs/stability.md, "The energy bound"; test_energy_bound.cpp).
    const double linear_bound = 1.0 / (1.0 - 0.9);
    std::ostringstream& table = stability_table();
    const char* only = std::getenv("STAB_STABILITY_MESH");  // one mesh, by name prefix (for experiments)
    for (const auto& mc : meshes()) {
        if (!take_mesh(mc.name))
            continue;
        if (only && mc.name.rfind(only, 0) != 0)
            continue;
        for (const double E : young)
            for (const double nu : poisson)
                for (const double rho : density) {
                    // every corner of the material range on the mixed mesh; two opposite
                    // corners (soft, incompressible, heavy; stiff, compressible, light) on the others
                    const bool corner_a = E == all_young[0] && nu == poisson[1] && rho == density[1];
                    const bool corner_b = E == all_young[1] && nu == poisson[0] && rho == density[0];
                    if (mc.name != "mixed" && !corner_a && !corner_b)
                        continue;
                    const Material mat{E, nu, rho};
                    SCOPED_TRACE(mc.name + " E=" + std::to_string(E) + " nu=" + std::to_string(nu) +
                                 " rho=" + std::to_string(rho));
                    const Outcome o = run_case(mc, mat);
                    EXPECT_GT(o.filtered, 0u);
                    EXPECT_EQ(o.linear.steps, filtered_steps) << runtime::step_status_name(o.linear.status);
                    EXPECT_LE(o.linear.energy_ratio, linear_bound);
                    EXPECT_LE(o.linear.growth, 1.5);
                    EXPECT_EQ(o.corotational.steps, filtered_steps)
                        << runtime::step_status_name(o.corotational.status);
                    EXPECT_LE(o.corotational.energy_ratio, 100.0);  // the runtime's own blow-up factor
                    EXPECT_EQ(o.implicit_linear.steps, filtered_steps)
                        << runtime::step_status_name(o.implicit_linear.status);
                    EXPECT_LE(o.implicit_linear.energy_ratio, linear_bound);
                    EXPECT_LE(o.implicit_linear.growth, 1.5);
                    // With corotational forces and rotations from the element's corners (the
                    // runtime's default) or from its patch, their derivative in the forces and in
                    // the implicit treatment's velocity solve, the implicit treatment with its
                    // default (damped) scheme keeps the linear bound in every case, and the filter
                    // alone with the patch's rotation does on the embedded elements; the filter
                    // alone with the default rotation and the implicit treatment with each
                    // element's own rotation are reported, not asserted (docs/stability.md,
                    // "Rotations from the corners"). The filter alone is not asserted on the tets
                    // that hang by one node ("sizes", and the mixed mesh that has them): at this
                    // speed the smallest spins by about a radian a step, and the filtered tet
                    // strains by order one (reported; the mass-scaling rival diverges there too).
                    const bool hangs_by_a_node = mc.name.rfind("sizes", 0) == 0 || mc.name == "mixed";
                    std::vector<const Run*> bounded = {&o.filter_linear, &o.implicit_corotational,
                                                       &o.implicit_corotational_patch};
                    if (!hangs_by_a_node)
                        bounded.push_back(&o.filter_corotational_patch);
                    for (const Run* r : bounded) {
                        EXPECT_EQ(r->steps, filtered_steps) << runtime::step_status_name(r->status);
                        EXPECT_LE(r->energy_ratio, linear_bound);
                        EXPECT_LE(r->growth, 1.5);
                    }
                    EXPECT_LE(o.lambda_ratio, 1.0 + 1e-9);
                    EXPECT_GT(o.unfiltered_lambda_ratio, 1.0);
                    EXPECT_GT(o.diverged_at, 0) << "the unfiltered model should diverge at this step";
                    EXPECT_TRUE(o.unfiltered_status == runtime::StepStatus::energy_blow_up ||
                                o.unfiltered_status == runtime::StepStatus::non_finite);
                    table << "| " << mc.name << " | " << fmt("%.0e", E) << " | " << nu << " | "
                          << fmt("%g", rho) << " | " << fmt("%.3g", o.dt) << " | " << fmt("%.3g", o.gain)
                          << " | " << o.filtered << " | " << fmt("%.4f", o.lambda_ratio) << " | "
                          << fmt("%.3f", o.linear.energy_ratio) << ", " << fmt("%.2f", o.linear.growth)
                          << " | " << run_cell(o.corotational) << " | "
                          << fmt("%.3f", o.implicit_linear.energy_ratio) << ", "
                          << fmt("%.2f", o.implicit_linear.growth) << " | "
                          << run_cell(o.implicit_corotational) << " | "
                          << run_cell(o.implicit_corotational_patch) << " | " << run_cell(o.filter_linear)
                          << " | " << run_cell(o.filter_corotational) << " | "
                          << run_cell(o.filter_corotational_patch) << " | "
                          << run_cell(o.implicit_own_rotation) << " | "
                          << fmt("%.3g", o.unfiltered_lambda_ratio) << " | " << o.diverged_at << " ("
                          << runtime::step_status_name(o.unfiltered_status) << ") |\n";
                }
    }
    std::cout << table.str();
    if (const char* out = std::getenv("STAB_STABILITY_TABLE"))
        std::ofstream(out) << table.str();
}

bool single_shape(const std::string& name) { return name != "mixed"; }
bool mixed(const std::string& name) { return name == "mixed"; }

TEST(Stability, ExtremeElementsAndMaterialsStayBoundedFilteredAndDivergeUnfiltered) {
    run_suite(single_shape, {1e3, 2e11});
}
// The mixed mesh runs every code path the extreme elements run, eight materials over: under the
// sanitizers it would take most of CI's budget for no new memory access, so it runs in the
// Release suite only (docs/robustness.md).
constexpr const char* mixed_skip =
    "the mixed mesh's numerical runs belong to the Release suite; the extreme elements cover the same code "
    "under the sanitizers";
TEST(Stability, MixedMeshSoftMaterialsStayBoundedFilteredAndDivergeUnfiltered) {
    if (test::sanitized)
        GTEST_SKIP() << mixed_skip;
    run_suite(mixed, {1e3});
}
TEST(Stability, MixedMeshStiffMaterialsStayBoundedFilteredAndDivergeUnfiltered) {
    if (test::sanitized)
        GTEST_SKIP() << mixed_skip;
    run_suite(mixed, {2e11});
}

// The 10⁻¹² sliver makes the implicit system's stiffness 10¹¹ times its mass: the block-Jacobi
// CG reports convergence for a wrong answer there (its recurrence drifts from the true
// residual). The solve checks the true residual, and the automatic solver goes direct. The
// rest-frame preconditioner is that system's exact inverse here (linear forces, one rotation):
// its CG converges at once, without CHOLMOD. The capacitance preconditioner would cancel the
// lifted corner's velocity (10⁻¹² of the cube's mass) away, so on this system it keeps the
// blocks: CG alone fails as block-Jacobi's does, said at every such step.
TEST(Stability, TheImplicitSolveOfA1e12SliverChecksItsResidualAndGoesDirect) {
    const auto all = meshes();
    const auto it = std::find_if(all.begin(), all.end(),
                                 [](const MeshCase& m) { return m.name.rfind("sliver", 0) == 0; });
    ASSERT_NE(it, all.end());
    TetMesh mesh = it->mesh;
    bake::validate(mesh);
    const Material mat{1e3, 0.499, 1e4};
    double well_omega2 = 0;
    for (std::size_t e = 0; e < it->well; ++e)
        well_omega2 = std::max(well_omega2, element::omega2_bound(corners(mesh, mesh.tets[e]), mat));
    bake::Settings s;
    s.material = mat;
    s.dt = 0.9 * 2.0 / std::sqrt(well_omega2);
    s.threads = 1;
    s.treatment = Treatment::implicit;
    const stab::Model model = bake::bake(mesh, s);
    const auto v0 = random_velocities(mesh.points.size(), 1e-4 * std::sqrt(well_omega2));
    struct Run {
        runtime::ImplicitSolver solver;
        runtime::ImplicitPreconditioner preconditioner;
    };
    for (const auto [solver, preconditioner] :
         {Run{runtime::ImplicitSolver::automatic, runtime::ImplicitPreconditioner::block_jacobi},
          Run{runtime::ImplicitSolver::cg, runtime::ImplicitPreconditioner::block_jacobi},
          Run{runtime::ImplicitSolver::cg, runtime::ImplicitPreconditioner::capacitance}}) {
        SCOPED_TRACE("preconditioner " + std::to_string(static_cast<int>(preconditioner)));
        runtime::Scene scene;
        scene.implicit.solver = solver;
        scene.implicit.preconditioner = preconditioner;
        scene.corotational = false;  // where the energy bound holds (docs/stability.md)
        auto created = runtime::Simulation::create(model, scene);
        ASSERT_TRUE(created.ok()) << created.error().message;
        auto& sim = created.value();
        ASSERT_TRUE(sim.set_velocities(v0));
        EXPECT_FALSE(sim.phases().cholmod);  // CG until it fails
        const auto e0 = sim.energy();
        const double initial = e0.kinetic + e0.added_kinetic + e0.elastic;
        double peak = initial;
        runtime::StepStatus status = runtime::StepStatus::ok;
        for (int k = 0; k < 200 && !runtime::is_failure(status); ++k) {
            status = sim.step();
            const auto& st = sim.last_step();
            peak = std::max(peak, st.kinetic_energy + st.added_kinetic_energy + st.elastic_energy);
        }
        if (solver == runtime::ImplicitSolver::automatic) {
            EXPECT_EQ(status, runtime::StepStatus::ok) << runtime::step_status_name(status);
            EXPECT_GT(sim.totals().projection_factorizations, 0);  // CHOLMOD took over
            EXPECT_EQ(sim.totals().projection_not_converged, 0);
            EXPECT_LE(peak, 1.0 / (1.0 - 0.9) * initial);  // symplectic Euler's peak at 0.9 c
        } else {
            // CG alone cannot solve it: said at every such step, never taken as converged.
            EXPECT_GT(sim.totals().projection_not_converged, 0);
            EXPECT_EQ(sim.totals().projection_factorizations, 0);
        }
    }
    {
        runtime::Scene scene;
        scene.implicit.solver = runtime::ImplicitSolver::cg;  // no fallback to hide behind
        scene.implicit.preconditioner = runtime::ImplicitPreconditioner::rest_frame;
        scene.corotational = false;
        auto created = runtime::Simulation::create(model, scene);
        ASSERT_TRUE(created.ok()) << created.error().message;
        auto& sim = created.value();
        ASSERT_TRUE(sim.set_velocities(v0));
        const auto e0 = sim.energy();
        const double initial = e0.kinetic + e0.added_kinetic + e0.elastic;
        double peak = initial;
        for (int k = 0; k < 200; ++k) {
            const auto status_k = sim.step();
            const auto& st = sim.last_step();
            ASSERT_EQ(status_k, runtime::StepStatus::ok)
                << "step " << k << ": " << runtime::step_status_name(status_k);
            EXPECT_LE(st.projection_iterations, 2) << "step " << k;
            peak = std::max(peak, st.kinetic_energy + st.added_kinetic_energy + st.elastic_energy);
        }
        EXPECT_EQ(sim.totals().projection_not_converged, 0);
        EXPECT_EQ(sim.totals().projection_factorizations, 0);
        EXPECT_LE(peak, 1.0 / (1.0 - 0.9) * initial);
    }
}

TEST(Stability, TheExtremeElementsHaveTheShapesTheyClaim) {
    for (const auto& mc : meshes()) {
        SCOPED_TRACE(mc.name);
        ASSERT_NO_THROW({
            TetMesh m = mc.mesh;
            bake::validate(m);
        });
        const auto& m = mc.mesh;
        double max_dihedral = 0, min_ratio = 1, min_rel_volume = 1, min_edge = 1e9, max_edge = 0;
        for (std::size_t e = mc.well; e < m.tets.size(); ++e) {
            const auto g = element::measure(corners(m, m.tets[e]));
            max_dihedral = std::max(max_dihedral, g.max_dihedral);
            min_ratio = std::min(min_ratio, g.edge_ratio);
            const double longest = *std::max_element(g.edge_length.begin(), g.edge_length.end());
            min_rel_volume = std::min(min_rel_volume, g.volume / (longest * longest * longest));
            min_edge = std::min(min_edge, *std::min_element(g.edge_length.begin(), g.edge_length.end()));
            max_edge = std::max(max_edge, longest);
        }
        if (mc.name.rfind("cap", 0) == 0) {
            EXPECT_NEAR(max_dihedral * 180 / M_PI, 179.99, 1e-6);
        } else if (mc.name.rfind("needle", 0) == 0) {
            EXPECT_NEAR(min_ratio, 1e-5, 1e-7);
        } else if (mc.name.rfind("sliver", 0) == 0) {
            EXPECT_NEAR(min_rel_volume, 1e-12, 1e-15);
        } else if (mc.name.rfind("sizes", 0) == 0) {
            EXPECT_NEAR(min_edge, 1e-4, 1e-15);  // the cube's edges are 1 .. 1.73
        } else {
            EXPECT_EQ(m.tets.size(), mc.well + 3 + 4);  // the cap, the needle, the sliver, four small tets
        }
    }
}

// The implicit schemes' step on a removed mode far stiffer than the step (the 10⁻¹² sliver's,
// ω²Δt² ≈ 10¹¹), in the limit: with y = Δt v, (xₙ₊₁, yₙ₊₁) = T (xₙ, yₙ), T = [[1 − 1/σ, θ],
// [−1/σ, θ]]; for σ = 1/(1 + θ) (the damped and midpoint schemes) T² = −θ I, so any quadratic
// energy of the mode is multiplied by exactly θ² every two steps: θ = 1 keeps it (midpoint), the
// damped scheme's retention θ drains it, and the backward scheme (σ = 1, θ = 0) has T² = 0.
// White-noise velocities put almost all of the initial energy into that mode (its added inertia
// is 10¹¹ times its mass), so the measured energy follows the limit.
TEST(Stability, ImplicitSchemesScaleAStiffRemovedModesEnergyByTheRetentionEveryTwoSteps) {
    const auto all = meshes();
    const auto it = std::find_if(all.begin(), all.end(),
                                 [](const MeshCase& c) { return c.name.rfind("sliver", 0) == 0; });
    ASSERT_NE(it, all.end());
    const Material mat{1e3, 0.499, 1e4};
    double well_omega2 = 0;
    for (std::size_t e = 0; e < it->well; ++e)
        well_omega2 = std::max(well_omega2, element::omega2_bound(corners(it->mesh, it->mesh.tets[e]), mat));
    bake::Settings s;
    s.material = mat;
    s.dt = 0.9 * 2.0 / std::sqrt(well_omega2);
    s.threads = 1;
    TetMesh mesh = it->mesh;
    const stab::Model model = bake::bake(mesh, s);
    const auto v0 = random_velocities(mesh.points.size(), 1e-4 * std::sqrt(well_omega2));
    struct Case {
        runtime::ImplicitScheme scheme;
        double retention;
        double ratio;  // E(n + 2) / E(n)
    };
    for (const Case c :
         {Case{runtime::ImplicitScheme::midpoint, 1.0, 1.0}, Case{runtime::ImplicitScheme::damped, 0.8, 0.64},
          Case{runtime::ImplicitScheme::damped, 0.5, 0.25}}) {
        runtime::Scene scene;
        scene.corotational = false;
        scene.filtered_treatment = runtime::FilteredTreatmentKind::implicit;
        scene.implicit.scheme = c.scheme;
        scene.implicit.retention = c.retention;
        scene.implicit.solver = runtime::ImplicitSolver::cholmod;
        auto created = runtime::Simulation::create(model, scene);
        ASSERT_TRUE(created.ok()) << created.error().message;
        auto& sim = created.value();
        ASSERT_TRUE(sim.set_velocities(v0));
        std::vector<double> energy;
        for (int n = 0; n < 24; ++n) {
            ASSERT_FALSE(runtime::is_failure(sim.step()));
            const auto& st = sim.last_step();
            energy.push_back(st.kinetic_energy + st.added_kinetic_energy + st.elastic_energy);
        }
        // While the mode holds far more than the cube's own motion (about 10⁻⁸ of the start).
        for (std::size_t n = 0; n + 2 < energy.size() && energy[n + 2] > 1e-4 * energy[0]; ++n)
            EXPECT_NEAR(energy[n + 2] / energy[n], c.ratio, 1e-3 * c.ratio)
                << "retention " << c.retention << ", steps " << n + 1 << " and " << n + 3;
    }
}

}  // namespace
