// SPDX-License-Identifier: MIT
#include "stab/bake/bake.hpp"

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <span>
#include <mutex>
#include <sstream>
#include <thread>

#include "stab/config.hpp"
#include "stab/core/stability.hpp"
#include "stab/core/error.hpp"
#include "hybrid.hpp"
#include "stab/element/bake_element.hpp"

#if STAB_WITH_TBB
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#endif

namespace stab::bake {
namespace {

using element::Corners;

/// Runs body(begin, end) over [0, count) on `threads` threads (0: all), in chunks, reporting
/// progress. Results must be written by index so that they do not depend on the scheduling.
template <class Body>
void parallel_chunks(std::size_t count, int threads, const ProgressSink& progress, std::size_t progress_base,
                     std::size_t progress_total, Body&& body) {
    constexpr std::size_t chunk = 4096;
    const std::size_t chunks = (count + chunk - 1) / chunk;
    std::atomic<std::size_t> done{0};
    std::mutex progress_mutex;
    auto run_chunk = [&](std::size_t c) {
        const std::size_t b = c * chunk, e = std::min(count, b + chunk);
        body(b, e);
        const std::size_t d = done.fetch_add(e - b) + (e - b);
        if (progress) {
            std::lock_guard lock(progress_mutex);
            progress(progress_base + d, progress_total);
        }
    };
#if STAB_WITH_TBB
    tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
    arena.execute([&] {
        tbb::parallel_for(tbb::blocked_range<std::size_t>(0, chunks, 1),
                          [&](const tbb::blocked_range<std::size_t>& r) {
                              for (std::size_t c = r.begin(); c != r.end(); ++c)
                                  run_chunk(c);
                          });
    });
#else
    (void)threads;
    for (std::size_t c = 0; c < chunks; ++c)
        run_chunk(c);
#endif
}

Corners corners(const TetMesh& mesh, std::size_t t) {
    Corners x;
    for (int i = 0; i < 4; ++i) {
        const auto& p = mesh.points[static_cast<std::size_t>(mesh.tets[t][i])];
        x.col(i) << p[0], p[1], p[2];
    }
    return x;
}

std::string element_error(const TetMesh& mesh, std::size_t t, const std::string& what) {
    std::ostringstream os;
    os << (mesh.source.empty() ? "mesh" : mesh.source) << ": tet " << t << ": " << what;
    return os.str();
}

}  // namespace

void check_settings(const Settings& s) {
    auto fail = [](const std::string& option, double value, const std::string& why) {
        std::ostringstream os;
        os << "invalid " << option << " = " << value << ": " << why;
        throw Exception(os.str());
    };
    const auto& m = s.material;
    if (!(m.young_modulus > 0) || !std::isfinite(m.young_modulus))
        fail("young-modulus", m.young_modulus, "must be a positive number of pascals");
    if (!(m.poisson_ratio > -1 && m.poisson_ratio < 0.5))
        fail("poisson-ratio", m.poisson_ratio, "must lie in (-1, 0.5)");
    if (!(m.density > 0) || !std::isfinite(m.density))
        fail("density", m.density, "must be positive (kg/m³)");
    if (!(s.damping >= 0) || !std::isfinite(s.damping))
        fail("damping", s.damping, "must be >= 0 (1/s)");
    if (s.integrator == Integrator::backward_euler)
        throw Exception(
            "integrator backward-euler is stable at every step, so there is nothing to filter: bake for the "
            "explicit integrator the model will run with (backward Euler can step any model at run time)");
    if (!(s.dt >= 0) || !std::isfinite(s.dt))
        fail("dt", s.dt, "must be positive (seconds), or 0 to choose one");
    if (!(s.safety > 0 && s.safety <= 1))
        fail("safety", s.safety, "must lie in (0, 1]");
    if (!(s.auto_step.filtered_fraction >= 0 && s.auto_step.filtered_fraction < 1))
        fail("auto-filtered-fraction", s.auto_step.filtered_fraction, "must lie in [0, 1)");
    if (s.threads < 0)
        fail("threads", s.threads, "must be 0 (all) or a positive count");
    if (static_cast<unsigned>(s.treatment) >= static_cast<unsigned>(treatment_count))
        fail("treatment", static_cast<double>(s.treatment), "unknown treatment code");
    if (static_cast<unsigned>(s.selection) >= static_cast<unsigned>(selection_count))
        fail("selection", static_cast<double>(s.selection), "unknown selection code");
    if (!(s.certify_margin >= 0 && s.certify_margin < 1))
        fail("certify-margin", s.certify_margin, "must lie in [0, 1)");
    if (!(s.hybrid_mass_limit >= 0) || !std::isfinite(s.hybrid_mass_limit))
        fail("hybrid-mass-limit", s.hybrid_mass_limit, "must be >= 0 (a fraction of the nodes' mass)");
}

namespace {

/// The smallest and largest corner mass ρ|Ve|/4 of the mesh's elements.
std::pair<double, double> corner_mass_range(const TetMesh& mesh, double density) {
    double lo = std::numeric_limits<double>::infinity(), hi = 0;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t) {
        const Corners x = corners(mesh, t);
        const double v =
            std::abs((x.col(1) - x.col(0)).cross(x.col(2) - x.col(0)).dot(x.col(3) - x.col(0))) / 6;
        const double me = element::corner_mass(v, density);
        lo = std::min(lo, me);
        hi = std::max(hi, me);
    }
    return {lo, hi};
}

}  // namespace

StepRange representable_steps(const TetMesh& mesh, const Settings& settings) {
    // ω²limit·me within [DBL_MIN, DBL_MAX] for me in [lo, hi], and ω²limit itself too (me = 1):
    // Δt = safety·c/√ω²limit in [safety·c·√max(1, hi)/√DBL_MAX, safety·c·√min(1, lo)/√DBL_MIN].
    const auto [lo, hi] = corner_mass_range(mesh, settings.material.density);
    const double sc = settings.safety * stab::stability_radius(settings.integrator, 0.0, 1.0);
    StepRange r;
    r.min = sc * std::sqrt(std::max(1.0, hi)) / std::sqrt(std::numeric_limits<double>::max());
    r.max = sc * std::sqrt(std::min(1.0, lo)) / std::sqrt(std::numeric_limits<double>::min());
    return r;
}

void check_step(const TetMesh& mesh, const Settings& settings) {
    const double dt = settings.dt;
    if (!(dt > 0) || mesh.tets.empty())
        return;  // automatic, or check_settings' and bake's errors
    const auto [lo, hi] = corner_mass_range(mesh, settings.material.density);
    const double c = stab::stability_radius(settings.integrator, settings.damping, dt);
    if (!(c > 0))
        return;  // bake() names the damping
    const double root = settings.safety * c / dt, limit = root * root;
    const double smallest = std::numeric_limits<double>::min(), largest = std::numeric_limits<double>::max();
    const bool over = !(limit <= largest) || !(limit * hi <= largest);
    const bool under = !(limit >= smallest) || !(limit * lo >= smallest);
    if (!over && !under)
        return;
    const StepRange r = representable_steps(mesh, settings);
    std::ostringstream os;
    os << "invalid dt = " << dt << " s (--dt): the filter limit omega2_limit = (safety·c/dt)² = " << limit
       << " 1/s² and the elements' me·omega2_limit (me " << lo << " to " << hi << " kg) "
       << (over ? "overflow" : "underflow")
       << " double precision; for this mesh and material --dt must lie in [" << r.min << ", " << r.max
       << "] s";
    throw Exception(os.str());
}

namespace {

// The bake's passes, in the order bake() runs them. Each parallel pass writes its results by
// element (or candidate) index, so that the model does not depend on the thread count.

/// Pass 0: the typical edge, the median of the elements' mean edge lengths (the `small` class
/// is measured against it, so it must be known before classifying).
double typical_edge_of(const TetMesh& mesh, int threads) {
    const std::size_t nt = mesh.tets.size();
    std::vector<double> mean_edge(nt);
    parallel_chunks(nt, threads, {}, 0, nt, [&](std::size_t b, std::size_t e) {
        for (std::size_t t = b; t < e; ++t) {
            const Corners x = corners(mesh, t);
            double sum = 0;
            for (const auto& edge : element::edge_nodes)
                sum += (x.col(edge[1]) - x.col(edge[0])).norm();
            mean_edge[t] = sum / 6;
        }
    });
    auto mid = mean_edge.begin() + static_cast<std::ptrdiff_t>(nt / 2);
    std::nth_element(mean_edge.begin(), mid, mean_edge.end());
    return *mid;
}

/// Pass 1: geometry, class and modal bound of every element (model.omega2, model.shape_class,
/// the measures when asked for); returns the volumes. Only what later passes need is kept; the
/// few filtered elements are measured again in pass 2. Throws on the first element (by index)
/// whose bound is not finite and positive.
std::vector<double> classify_and_bound(const TetMesh& mesh, const Settings& settings, double typical_edge,
                                       Model& model, ElementMeasures* measures) {
    const std::size_t nt = mesh.tets.size();
    model.omega2.resize(nt);
    model.shape_class.resize(nt);
    std::vector<double> volume(nt);
    if (measures) {
        measures->volume.resize(nt);
        measures->min_dihedral_deg.resize(nt);
        measures->max_dihedral_deg.resize(nt);
        measures->edge_ratio.resize(nt);
    }
    constexpr double deg = 180.0 / 3.14159265358979323846;
    std::atomic<std::size_t> bad_element{nt};
    parallel_chunks(nt, settings.threads, settings.progress, 0, nt, [&](std::size_t b, std::size_t e) {
        for (std::size_t t = b; t < e; ++t) {
            const element::ElementBound eb = element::bound_element(corners(mesh, t), settings.material,
                                                                    typical_edge, settings.thresholds);
            const element::Geometry& g = eb.geometry;
            volume[t] = g.volume;
            model.shape_class[t] = static_cast<std::uint8_t>(eb.shape_class);
            const double me = eb.corner_mass;
            const double w2 = eb.omega2;
            model.omega2[t] = w2;
            if (measures) {
                measures->volume[t] = g.volume;
                measures->min_dihedral_deg[t] = g.min_dihedral * deg;
                measures->max_dihedral_deg[t] = g.max_dihedral * deg;
                // Verdict's (ParaView's Mesh Quality) edge ratio: longest / shortest, >= 1.
                const auto [lmin, lmax] = std::minmax_element(g.edge_length.begin(), g.edge_length.end());
                measures->edge_ratio[t] = *lmin > 0 ? *lmax / *lmin : std::numeric_limits<double>::max();
            }
            if (!(w2 > 0) || !std::isfinite(w2) || !(me > 0)) {
                std::size_t cur = bad_element.load();
                while (t < cur && !bad_element.compare_exchange_weak(cur, t)) {}
            }
        }
    });
    if (bad_element.load() < nt) {
        const std::size_t t = bad_element.load();
        std::ostringstream os;
        os << "non-finite or non-positive modal bound (omega2 = " << model.omega2[t]
           << ", volume = " << volume[t] << "): is the mesh validated?";
        throw Exception(element_error(mesh, t, os.str()));
    }
    return volume;
}

/// The step and the clamp limit it implies.
struct Step {
    double dt = 0;            ///< s
    bool automatic = false;   ///< chosen by AutoStep
    double radius = 0;        ///< c at dt
    double critical = 0;      ///< the unfiltered element-bound step, s
    double omega2_limit = 0;  ///< 1/s²
};

/// The step: given, or the one at which the requested fraction of elements is filtered.
/// With damping, c depends on Δt (c = √(4 − 2αΔt) for symplectic Euler); the fixed point of
/// Δt = s·c(Δt)/ω is reached by a few substitutions since c decreases with Δt.
Step choose_step(const Settings& settings, const std::vector<double>& omega2) {
    const double safety = settings.safety, alpha = settings.damping;
    auto step_for = [&](double w2, double s) {
        return stab::largest_stable_dt(settings.integrator, alpha, w2, s);
    };
    Step st;
    st.dt = settings.dt;
    st.automatic = st.dt == 0;
    double omega2_at_fraction = 0;
    if (st.automatic) {
        std::vector<double> sorted = omega2;
        const auto k = static_cast<std::size_t>(
            std::floor(settings.auto_step.filtered_fraction * static_cast<double>(omega2.size())));
        std::nth_element(sorted.begin(), sorted.begin() + static_cast<std::ptrdiff_t>(k), sorted.end(),
                         std::greater<>());
        omega2_at_fraction = sorted[k];
        st.dt = step_for(sorted[k], safety);
    }
    st.radius = stab::stability_radius(settings.integrator, alpha, st.dt);
    if (!(st.radius > 0))
        throw Exception("damping = " + std::to_string(alpha) + " /s is too strong for dt = " +
                        std::to_string(st.dt) + " s: no mode is stable when damping × dt >= 2");
    st.critical = step_for(*std::max_element(omega2.begin(), omega2.end()), 1.0);
    st.omega2_limit = (safety * st.radius / st.dt) * (safety * st.radius / st.dt);
    if (st.automatic)
        st.omega2_limit = std::max(st.omega2_limit, omega2_at_fraction);  // rounding must not filter one more
    return st;
}

/// The mesh's arrays in the model: rest positions, tets, lumped node masses, and the
/// per-element filter and constraint codes, still all unfiltered.
void copy_mesh(const TetMesh& mesh, const Settings& settings, const std::vector<double>& volume,
               Model& model) {
    const std::size_t nt = mesh.tets.size(), nn = mesh.points.size();
    model.rest_positions.resize(3 * nn);
    for (std::size_t i = 0; i < nn; ++i)
        for (int k = 0; k < 3; ++k)
            model.rest_positions[3 * i + static_cast<std::size_t>(k)] = mesh.points[i][k];
    model.tets.resize(4 * nt);
    for (std::size_t t = 0; t < nt; ++t)
        for (int k = 0; k < 4; ++k)
            model.tets[4 * t + static_cast<std::size_t>(k)] = mesh.tets[t][k];
    model.node_mass.assign(nn, 0.0);
    for (std::size_t t = 0; t < nt; ++t)  // sequential: the summation order is fixed
        for (auto v : mesh.tets[t])
            model.node_mass[static_cast<std::size_t>(v)] +=
                element::corner_mass(volume[t], settings.material.density);
    model.filtered_modes.assign(nt, 0);
    model.constraint_kind.assign(nt, static_cast<std::uint8_t>(ConstraintKind::none));
}

/// The elements above the element bound with their filter results, position by position.
struct Candidates {
    std::vector<std::int32_t> tets;
    std::vector<element::Filtered> filtered;
    std::vector<element::Geometry> geometry;
    std::vector<double> mu;  ///< μe, 1/s² (filled by rank_by_global_cost)
    std::size_t size() const { return tets.size(); }

    /// Moves the first `k` candidates whose `drop` flag is 0 to the front, in their order, and
    /// returns how many they are (the later positions are left unspecified).
    std::size_t keep_first(std::size_t k, const std::vector<std::uint8_t>& drop) {
        std::size_t kept = 0;
        for (std::size_t f = 0; f < k; ++f)
            if (!drop[f]) {
                tets[kept] = tets[f];
                filtered[kept] = std::move(filtered[f]);
                geometry[kept] = std::move(geometry[f]);
                if (!mu.empty())
                    mu[kept] = mu[f];
                ++kept;
            }
        return kept;
    }
};

/// Pass 2: every element above the element bound, in decreasing ω²e (ties by index), filtered.
Candidates filter_candidates(const TetMesh& mesh, const Settings& settings, const Model& model,
                             double typical_edge, double omega2_limit) {
    Candidates c;
    for (std::size_t t = 0; t < mesh.tets.size(); ++t)
        if (model.omega2[t] > omega2_limit)
            c.tets.push_back(static_cast<std::int32_t>(t));
    std::stable_sort(c.tets.begin(), c.tets.end(), [&](std::int32_t a, std::int32_t b) {
        return model.omega2[static_cast<std::size_t>(a)] > model.omega2[static_cast<std::size_t>(b)];
    });
    const std::size_t nc = c.size();
    c.filtered.resize(nc);
    c.geometry.resize(nc);
    parallel_chunks(nc, settings.threads, settings.progress, 0, nc, [&](std::size_t b, std::size_t e) {
        for (std::size_t f = b; f < e; ++f) {
            const auto t = static_cast<std::size_t>(c.tets[f]);
            const Corners x = corners(mesh, t);
            // The same per-element calls as a runtime cut (stab/element/bake_element.hpp).
            const element::ElementBound eb =
                element::bound_element(x, settings.material, typical_edge, settings.thresholds);
            c.geometry[f] = eb.geometry;
            c.filtered[f] = element::filter_element(x, eb, settings.material, omega2_limit);
        }
    });
    return c;
}

/// The certified selection ranks the candidates by what they cost the assembled operator, not
/// by their own bound: μe = λmax(De^-1/2 Ke De^-1/2) over the element's free DOFs, De the
/// assembled (lumped) masses of its corners. Any vector on those DOFs has a Rayleigh quotient
/// of M⁻¹K at least its quotient for Ke alone (the other elements add ⪰ 0), so λmax(M⁻¹K') ≥ μe
/// while e is unfiltered: every candidate with μe above the limit must be filtered, whatever
/// the rest, and these come first. ω²e uses the element's own corner mass and ranks a tiny
/// element whose corners carry big neighbours' mass far above what it costs globally.
/// (The bisection of `certify` is correct for any fixed order: filtering a prefix only lowers K'.)
/// Reorders `c` by decreasing μe; returns how many have μe above the limit (Summary::necessary).
std::size_t rank_by_global_cost(const TetMesh& mesh, const Settings& settings, const Model& model,
                                const std::vector<std::uint8_t>& fixed, double omega2_limit, Candidates& c) {
    const std::size_t nc = c.size();
    std::vector<double> key(nc);
    parallel_chunks(nc, settings.threads, {}, 0, nc, [&](std::size_t b, std::size_t e) {
        for (std::size_t f = b; f < e; ++f) {
            const auto t = static_cast<std::size_t>(c.tets[f]);
            element::Vec12 scale;
            for (int a = 0; a < 4; ++a) {
                const auto node = static_cast<std::size_t>(mesh.tets[t][a]);
                const double w = !fixed.empty() && fixed[node] ? 0.0 : 1 / std::sqrt(model.node_mass[node]);
                for (int k = 0; k < 3; ++k)
                    scale(3 * a + k) = w;
            }
            const element::Filtered& fe = c.filtered[f];
            const element::Mat12 phi = scale.asDiagonal() * fe.eigenvectors;
            const element::Mat12 scaled = phi * fe.eigenvalues.asDiagonal() * phi.transpose();
            const Eigen::SelfAdjointEigenSolver<element::Mat12> es(scaled, Eigen::EigenvaluesOnly);
            // Rounded to 30 significant bits, so that mirror-image elements tie exactly and
            // keep their ω²e order rather than an order their rounding picks.
            int exponent = 0;
            const double mantissa = std::frexp(es.eigenvalues()(11), &exponent);
            key[f] = std::ldexp(std::round(std::ldexp(mantissa, 30)), exponent - 30);
        }
    });
    std::size_t necessary = 0;
    for (std::size_t f = 0; f < nc; ++f)
        necessary += key[f] > omega2_limit ? 1 : 0;
    std::vector<std::size_t> perm(nc);
    for (std::size_t f = 0; f < nc; ++f)
        perm[f] = f;
    std::stable_sort(perm.begin(), perm.end(), [&](std::size_t a, std::size_t b) { return key[a] > key[b]; });
    Candidates sorted;
    sorted.mu.resize(nc);
    sorted.tets.resize(nc);
    sorted.filtered.resize(nc);
    sorted.geometry.resize(nc);
    for (std::size_t f = 0; f < nc; ++f) {
        sorted.tets[f] = c.tets[perm[f]];
        sorted.mu[f] = key[perm[f]];
        sorted.filtered[f] = std::move(c.filtered[perm[f]]);
        sorted.geometry[f] = std::move(c.geometry[perm[f]]);
    }
    c = std::move(sorted);
    return necessary;
}

/// What the certified selection found.
struct Certification {
    std::size_t selected = 0;      ///< the first `selected` candidates are filtered
    double certified_lambda = 0;   ///< 1/s², the accepted estimate
    double lambda_unfiltered = 0;  ///< 1/s², the estimate with nothing filtered
    int lanczos_runs = 0;
    double seconds = 0;
    std::size_t mass_elements = 0;  ///< hybrid: selected elements given mass instead
    /// Even every candidate filtered left the estimate above the accepted value: the model is
    /// the element-bound one, which the element bound certifies (`certified_lambda` is then the
    /// estimate it measured).
    bool fell_back = false;
};

/// The certificate's operator over the physical masses (Ke formed as it is assembled: no
/// #tets × 144 array beside the sparse matrix), and each candidate's correction −ΔKe =
/// −Φ (Λ − Λ') Φᵀ, from its eigenpairs (exactly ⪯ 0).
struct CertificateOperator {
    ScaledStiffness op;
    std::vector<element::Mat12> corrections;  ///< per candidate, in ranking order
};

CertificateOperator certificate_operator(const TetMesh& mesh, const Settings& settings, const Model& model,
                                         const std::vector<double>& volume,
                                         const std::vector<std::uint8_t>& fixed, double omega2_limit,
                                         const Candidates& c) {
    CertificateOperator out{
        ScaledStiffness(
            model.tets, model.node_mass, fixed,
            [&](std::size_t t) { return element::stiffness(corners(mesh, t), settings.material); }),
        std::vector<element::Mat12>(c.size())};
    for (std::size_t f = 0; f < c.size(); ++f) {
        const element::Filtered& fe = c.filtered[f];
        element::Vec12 removed = element::Vec12::Zero();
        const double limit_e =
            element::corner_mass(volume[static_cast<std::size_t>(c.tets[f])], settings.material.density) *
            omega2_limit;
        for (int i = 0; i < 12; ++i)
            removed(i) = std::max(0.0, fe.eigenvalues(i) - limit_e);
        out.corrections[f] = -(fe.eigenvectors * removed.asDiagonal() * fe.eigenvectors.transpose());
    }
    return out;
}

/// The certified selection: the fewest candidates, in decreasing μe, for which the Lanczos
/// estimate of λmax(M⁻¹K') is at most (1 − margin)·limit. Filtering one more element lowers
/// K' in the Loewner order (ΔKe ⪰ 0), so λmax does not grow with k and a bisection finds the
/// smallest k. The operator is K − Σ ΔKe over the first k candidates. Every treatment is
/// stable under this certificate (the implicit schemes: docs/accuracy.md).
Certification certify(const Settings& settings, CertificateOperator& cop, double omega2_limit,
                      const Candidates& c) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::size_t nc = c.size();
    Certification out;
    ScaledStiffness& op = cop.op;
    op.set_threads(settings.threads);
    op.set_corrections(c.tets, cop.corrections);
    const double accept = (1 - settings.certify_margin) * omega2_limit;
    Eigen::VectorXd vec;
    auto estimate = [&](std::size_t k) {
        const auto start = std::chrono::steady_clock::now();
        op.set_active(k);
        ++out.lanczos_runs;
        const LambdaMax r = lambda_max(op, settings.lanczos, &vec);
        stab::log(LogLevel::debug,
                  "bake: certified selection: " + std::to_string(k) + " filtered: lambda_max " +
                      std::to_string(r.lambda_max) + " 1/s^2 (accepted up to " + std::to_string(accept) +
                      "), " + std::to_string(r.restarts) + " restarts, " +
                      std::to_string(
                          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count()) +
                      " s");
        return r.lambda_max;
    };
    out.lambda_unfiltered = estimate(0);
    if (out.lambda_unfiltered <= accept) {
        out.selected = 0;
        out.certified_lambda = out.lambda_unfiltered;
    } else {
        std::size_t lo = 0, hi = nc;  // λ(lo) fails; λ(hi) is certified (unless it fell back)
        double lambda_hi = estimate(nc);
        if (!(lambda_hi <= accept)) {
            // The filter clamps to the limit, the certificate accepts (1 − margin) of it: where
            // clamped elements alone set the spectrum, no prefix passes. Every candidate filtered
            // is the element-bound model, stable by the element bound itself.
            stab::log(LogLevel::warning,
                      "bake: certified selection: with every element above the element bound filtered the "
                      "estimate " +
                          std::to_string(lambda_hi) + " 1/s^2 is above the accepted " +
                          std::to_string(accept) + " 1/s^2 (margin " +
                          std::to_string(settings.certify_margin) +
                          "); the model is the element-bound one, which its element bound certifies");
            out.fell_back = true;
        }
        while (!out.fell_back && hi - lo > 1) {
            const std::size_t half = lo + (hi - lo) / 2;
            const double l = estimate(half);
            if (l <= accept) {
                hi = half;
                lambda_hi = l;
            } else {
                lo = half;
            }
        }
        out.selected = hi;
        out.certified_lambda = lambda_hi;
    }
    out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return out;
}

/// The hybrid treatment's choice among the certified selection (hybrid.hpp): the elements given
/// mass leave the candidates (they stay unfiltered, with the whole Ke), their corners' masses
/// are raised into `model.node_mass` and recorded in `model.added_mass`; the rest stay first in
/// `c`, in ranking order, and `cert` counts them and holds the final estimate.
void add_hybrid_mass(const Settings& settings, CertificateOperator& cop,
                     const std::vector<std::uint8_t>& fixed, double omega2_limit, Candidates& c,
                     Certification& cert, Model& model) {
    const std::size_t k = cert.selected;
    const detail::HybridChoice choice = detail::choose_hybrid(
        cop.op, model.tets, model.node_count(), std::span<const std::int32_t>(c.tets).first(k),
        std::span<const double>(c.mu).first(k), cop.corrections, cert.certified_lambda,
        (1 - settings.certify_margin) * omega2_limit, settings.hybrid_mass_limit, settings.lanczos);
    cert.lanczos_runs += choice.lanczos_runs;
    cert.certified_lambda = choice.certified_lambda;
    cert.mass_elements = choice.mass_elements;
    cert.selected = c.keep_first(k, choice.mass);
    if (choice.mass_elements == 0)
        return;
    model.added_mass.assign(model.node_count(), 0.0);
    for (std::size_t i = 0; i < model.node_count(); ++i)
        if (choice.factor[i] > 1 && (fixed.empty() || !fixed[i])) {
            const double before = model.node_mass[i];
            model.node_mass[i] = before * choice.factor[i];
            model.added_mass[i] = model.node_mass[i] - before;
        }
}

/// The hybrid treatment on the element bound (hybrid.hpp): the candidates given mass leave
/// `c` (they stay unfiltered, with the whole Ke, and their bound over the scaled corner mass,
/// ω²e / se = the limit, goes into `model.omega2`); their corners' masses are raised into
/// `model.node_mass` and recorded in `model.added_mass`; the rest stay first in `c`, and `cert`
/// counts them and the mass elements.
void add_element_bound_mass(const Settings& settings, const std::vector<double>& volume,
                            const std::vector<std::uint8_t>& fixed, double omega2_limit, Candidates& c,
                            Certification& cert, Model& model) {
    const std::size_t nc = c.size();
    std::vector<double> w2(nc), me(nc);
    for (std::size_t f = 0; f < nc; ++f) {
        const auto t = static_cast<std::size_t>(c.tets[f]);
        w2[f] = model.omega2[t];
        me[f] = element::corner_mass(volume[t], settings.material.density);
    }
    const detail::ElementBoundChoice choice = detail::choose_element_bound_hybrid(
        model.tets, model.node_mass, fixed, c.tets, w2, me, omega2_limit, settings.hybrid_mass_limit);
    for (std::size_t f = 0; f < nc; ++f)
        if (choice.mass[f])
            model.omega2[static_cast<std::size_t>(c.tets[f])] = omega2_limit;
    cert.selected = c.keep_first(nc, choice.mass);
    cert.mass_elements = choice.mass_elements;
    if (std::any_of(choice.added.begin(), choice.added.end(), [](double a) { return a > 0; })) {
        model.added_mass = choice.added;
        for (std::size_t i = 0; i < model.node_count(); ++i)
            model.node_mass[i] += choice.added[i];
    }
}

/// The first `selected` candidates into the model, ascending by element: their filtered
/// stiffness, clamped mode counts and the treatment's constraints (class constraints through
/// the shared constraint set, whose edges shared by several filtered elements are stored once;
/// modal constraints one per clamped mode).
void store_filtered(const TetMesh& mesh, const Settings& settings, const Candidates& c, std::size_t selected,
                    Model& model) {
    std::vector<std::size_t> order(selected);
    for (std::size_t f = 0; f < selected; ++f)
        order[f] = f;
    std::sort(order.begin(), order.end(),
              [&](std::size_t a, std::size_t b) { return c.tets[a] < c.tets[b]; });
    const std::size_t nf = selected;
    model.filtered.resize(nf);
    model.filtered_stiffness.resize(nf * 144);
    std::vector<element::ElementConstraints> local(nf);
    std::vector<std::array<std::int32_t, 4>> filtered_tets(nf);
    std::vector<std::int32_t> reclamped;  // elements whose K' was rounding noise (filter_stiffness)
    for (std::size_t f = 0; f < nf; ++f) {
        const std::size_t src = order[f];
        const auto t = static_cast<std::size_t>(c.tets[src]);
        model.filtered[f] = c.tets[src];
        filtered_tets[f] = mesh.tets[t];
        const element::Filtered& fe = c.filtered[src];
        if (fe.reclamped)
            reclamped.push_back(model.filtered[f]);
        for (int r = 0; r < 12; ++r)
            for (int col = 0; col < 12; ++col)
                model.filtered_stiffness[144 * f + static_cast<std::size_t>(12 * r + col)] =
                    fe.stiffness(r, col);
        const int modes = std::max(1, fe.clamped_modes);
        model.filtered_modes[t] = static_cast<std::uint8_t>(std::min(modes, 255));
        if (settings.treatment == Treatment::class_constraints) {
            local[f] = element::class_constraints(c.geometry[src],
                                                  static_cast<ShapeClass>(model.shape_class[t]), modes);
            model.constraint_kind[t] = static_cast<std::uint8_t>(local[f].local.kind);
        } else if (settings.treatment == Treatment::modal_constraints) {
            // One constraint per clamped mode: the top `modes` eigenvectors (ascending order).
            model.constraint_kind[t] = static_cast<std::uint8_t>(ConstraintKind::modal);
            for (int k = 0; k < modes; ++k) {
                model.modal_element.push_back(static_cast<std::int32_t>(t));
                const auto phi = fe.eigenvectors.col(11 - k);
                for (int i = 0; i < 12; ++i)
                    model.modal_vectors.push_back(phi(i));
            }
        }
    }
    if (!reclamped.empty()) {
        const std::size_t n = reclamped.size();
        stab::log(LogLevel::warning,
                  std::to_string(n) + " filtered elements (first: tet " + std::to_string(reclamped.front()) +
                      ") are stiffer than double precision resolves at this step (λmax(Ke) / limit > 7e10): "
                      "their kept modes were rounding noise and were clamped again");
    }
    element::build_constraint_set(filtered_tets, local, model.rest_positions, model);
}

/// The model's identity: the baked fixed mask (none when it fixes nothing) and the hashes of
/// the mesh and of every setting that shaped the bake (`too_large`: the certified selection
/// gave way to the element bound for the mesh's size).
void seal(const TetMesh& mesh, const Settings& settings, bool automatic, bool too_large, Model& model) {
    if (!mesh.fixed.empty()) {
        model.fixed = mesh.fixed;
        if (std::none_of(model.fixed.begin(), model.fixed.end(), [](auto f) { return f != 0; }))
            model.fixed.clear();
    }
    auto& info = model.info;
    info.mesh_hash = mesh_hash(model.rest_positions, model.tets);
    const auto& th = settings.thresholds;
    // Only a hybrid bake hashes its mass limit, so that every other bake keeps its identity.
    std::vector<double> extra = {
        th.short_edge_ratio,
        th.flat_dihedral_deg,
        th.sharp_dihedral_deg,
        th.small_size_ratio,
        static_cast<double>(settings.treatment),
        automatic ? 1.0 : 0.0,
        settings.auto_step.filtered_fraction,
        static_cast<double>(settings.integrator),
        settings.damping,
        static_cast<double>(settings.selection),
        settings.selection == FilterSelection::certified ? settings.certify_margin : 0.0};
    if (settings.treatment == Treatment::hybrid)
        extra.push_back(settings.hybrid_mass_limit);
    // The size limit only where it took effect: below it, a certified bake keeps its identity.
    if (too_large)
        extra.push_back(static_cast<double>(settings.certify_max_elements));
    info.settings_hash = settings_hash(info, std::span<const double>(extra));
}

Summary summarize(const Model& model, const Settings& settings, const Step& step, std::size_t candidates,
                  std::size_t necessary, const Certification& cert) {
    Summary s;
    s.nodes = model.node_mass.size();
    s.tets = model.omega2.size();
    for (std::size_t t = 0; t < s.tets; ++t) {
        ++s.per_class[model.shape_class[t]];
        if (model.filtered_modes[t] > 0) {
            ++s.filtered_per_class[model.shape_class[t]];
            s.filtered_modes += model.filtered_modes[t];
        }
    }
    s.filtered_elements = model.filtered.size();
    s.edge_constraints = model.edge_rest.size();
    s.height_constraints = model.height_rest.size();
    s.volume_constraints = model.volume_rest.size();
    s.dt = step.dt;
    s.dt_automatic = step.automatic;
    s.dt_critical_unfiltered = step.critical;
    s.gain = step.dt / step.critical;
    s.omega2_limit = step.omega2_limit;
    s.treatment = settings.treatment;
    s.selection = model.info.selection;  // element-bound where the certified selection fell back
    s.candidates = candidates;
    s.necessary = necessary;
    s.modal_constraints = model.modal_element.size();
    s.certified_lambda = cert.certified_lambda;
    s.global_lambda_unfiltered = cert.lambda_unfiltered;
    s.lanczos_runs = cert.lanczos_runs;
    s.certify_seconds = cert.seconds;
    s.mass_elements = cert.mass_elements;
    s.added_mass_fraction = added_mass_fraction(model);
    return s;
}

}  // namespace

// validate → classify and bound → step → filter → (certified: rank, certify) → constraints → seal
Model bake(const TetMesh& mesh, const Settings& settings, Summary* summary, ElementMeasures* measures) {
    check_settings(settings);
    check_step(mesh, settings);
    if (mesh.tets.empty())
        throw Exception((mesh.source.empty() ? "mesh" : mesh.source) + ": no tetrahedra to bake");

    Model model;
    const double typical_edge = typical_edge_of(mesh, settings.threads);
    const std::vector<double> volume = classify_and_bound(mesh, settings, typical_edge, model, measures);
    const Step step = choose_step(settings, model.omega2);
    auto& info = model.info;
    info.material = settings.material;
    info.dt = step.dt;
    info.stability_radius = step.radius;
    info.safety = settings.safety;
    info.omega2_limit = step.omega2_limit;
    info.typical_edge = typical_edge;
    copy_mesh(mesh, settings, volume, model);

    Candidates candidates = filter_candidates(mesh, settings, model, typical_edge, step.omega2_limit);
    const std::size_t nc = candidates.size();
    Certification cert;
    cert.selected = nc;
    std::size_t necessary = 0;
    std::string selection_note;
    const bool too_large = settings.selection == FilterSelection::certified &&
                           settings.certify_max_elements > 0 &&
                           mesh.tets.size() > settings.certify_max_elements;
    if (too_large) {
        selection_note = "the mesh's " + std::to_string(mesh.tets.size()) +
                         " elements are above certify-max-elements (" +
                         std::to_string(settings.certify_max_elements) +
                         "): the element bound selects (certify-max-elements = 0 certifies any size)";
        stab::log(LogLevel::info, "bake: certified selection: " + selection_note);
        cert.fell_back = true;
    }
    // The fixed nodes the certificate leaves out of the spectrum and the hybrid adds no mass to
    // (none unless the mesh marks each node).
    std::vector<std::uint8_t> fixed;
    if (mesh.fixed.size() == mesh.points.size())
        fixed = mesh.fixed;
    if (!too_large && settings.selection == FilterSelection::certified) {
        if (nc > 0)
            necessary = rank_by_global_cost(mesh, settings, model, fixed, step.omega2_limit, candidates);
        CertificateOperator cop =
            certificate_operator(mesh, settings, model, volume, fixed, step.omega2_limit, candidates);
        cert = certify(settings, cop, step.omega2_limit, candidates);
        if (settings.treatment == Treatment::hybrid && !cert.fell_back)
            add_hybrid_mass(settings, cop, fixed, step.omega2_limit, candidates, cert, model);
        if (cert.fell_back)
            selection_note =
                "with every element above the element bound filtered the Lanczos estimate is above (1 - "
                "certify-margin) x the limit: the model is the element-bound one, which its element bound "
                "certifies";
    }
    // On the element bound (chosen, or where the certified selection gave way to it) the hybrid
    // gives mass by the element bound itself, which certifies the result with no estimate.
    const bool element_bound = settings.selection == FilterSelection::element_bound || cert.fell_back;
    if (settings.treatment == Treatment::hybrid && element_bound)
        add_element_bound_mass(settings, volume, fixed, step.omega2_limit, candidates, cert, model);
    store_filtered(mesh, settings, candidates, cert.selected, model);
    info.treatment = settings.treatment;
    info.selection = cert.fell_back ? FilterSelection::element_bound : settings.selection;
    info.certified_lambda = cert.fell_back ? 0.0 : cert.certified_lambda;
    seal(mesh, settings, step.automatic, too_large, model);
    if (summary) {
        *summary = summarize(model, settings, step, nc, necessary, cert);
        summary->selection_note = std::move(selection_note);
    }
    return model;
}

}  // namespace stab::bake
