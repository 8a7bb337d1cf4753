// SPDX-License-Identifier: MIT
#include "scene_keys.hpp"

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <vector>

#include "terminal.hpp"

namespace stab::tools::scene_keys {
namespace {

// ---------------------------------------------------------------------------------------------
// Values: numbers, lists of numbers, booleans and names, each refused with the key it belongs to.

double to_double(const Key& k, const Value& v, const std::string& text) {
    std::istringstream is(text);
    double x = 0;
    std::string rest;
    if (!(is >> x) || (is >> rest) || !std::isfinite(x))
        bad(v.where, k.file_key(), text, "expected one finite number");
    return x;
}
double to_double(const Key& k, const Value& v) { return to_double(k, v, v.text); }

int to_int(const Key& k, const Value& v, const std::string& text) {
    const double x = to_double(k, v, text);
    if (x != std::floor(x) || std::abs(x) > 2e9)
        bad(v.where, k.file_key(), text, "expected an integer");
    return static_cast<int>(x);
}
int to_int(const Key& k, const Value& v) { return to_int(k, v, v.text); }

bool to_bool(const Key& k, const Value& v) {
    const auto& t = v.text;
    if (t == "true" || t == "1" || t == "yes" || t == "on")
        return true;
    if (t == "false" || t == "0" || t == "no" || t == "off")
        return false;
    bad(v.where, k.file_key(), t, "expected true or false");
}

template <std::size_t N>
std::array<double, N> to_array(const Key& k, const Value& v) {
    std::istringstream words(v.text);
    std::vector<std::string> tokens;
    for (std::string w; words >> w;)
        tokens.push_back(w);
    const std::string expected = "expected " + std::to_string(N) + " finite numbers";
    if (tokens.size() != N)
        bad(v.where, k.file_key(), v.text, expected + ", got " + std::to_string(tokens.size()) + " values");
    std::array<double, N> a{};
    for (std::size_t i = 0; i < N; ++i) {
        std::istringstream is(tokens[i]);
        std::string rest;
        if (!(is >> a[i]) || (is >> rest) || !std::isfinite(a[i]))
            bad(v.where, k.file_key(), v.text, expected + ": '" + tokens[i] + "' is not one");
    }
    return a;
}

std::vector<std::string> words(const std::string& text) {
    std::istringstream is(text);
    std::vector<std::string> out;
    for (std::string w; is >> w;)
        out.push_back(w);
    return out;
}

/// A path from a scene file is relative to the file; one from the command line to the
/// working folder.
std::filesystem::path to_path(const Value& v) {
    std::filesystem::path p = v.text;
    return (!v.on_command_line() && p.is_relative()) ? v.base / p : p;
}

/// The names of an enumeration's values in scene files, in the order the error lists them.
template <class E>
struct Choice {
    const char* name;
    E value;
};

template <class E, std::size_t N>
E to_choice(const Key& k, const Value& v, const Choice<E> (&choices)[N]) {
    for (const auto& c : choices)
        if (v.text == c.name)
            return c.value;
    std::string expected = "expected ";
    for (std::size_t i = 0; i < N; ++i)
        expected += std::string(i == 0 ? "" : i + 1 == N ? " or " : ", ") + choices[i].name;
    bad(v.where, k.file_key(), v.text, expected);
}

template <class E, std::size_t N>
std::string choice_name(E value, const Choice<E> (&choices)[N]) {
    for (const auto& c : choices)
        if (c.value == value)
            return c.name;
    return "unknown";
}

constexpr Choice<Integrator> integrators[] = {{"symplectic-euler", Integrator::symplectic_euler},
                                              {"stormer-verlet", Integrator::stormer_verlet},
                                              {"fourth-order", Integrator::fourth_order}};
constexpr Choice<Treatment> treatments[] = {{"class-constraints", Treatment::class_constraints},
                                            {"modal-constraints", Treatment::modal_constraints},
                                            {"implicit", Treatment::implicit},
                                            {"none", Treatment::none},
                                            {"hybrid", Treatment::hybrid}};
constexpr Choice<FilterSelection> selections[] = {{"element-bound", FilterSelection::element_bound},
                                                  {"certified", FilterSelection::certified}};
constexpr Choice<runtime::ImplicitScheme> schemes[] = {{"automatic", runtime::ImplicitScheme::automatic},
                                                       {"midpoint", runtime::ImplicitScheme::midpoint},
                                                       {"trapezoidal", runtime::ImplicitScheme::trapezoidal},
                                                       {"backward", runtime::ImplicitScheme::backward},
                                                       {"damped", runtime::ImplicitScheme::damped}};
constexpr Choice<runtime::ImplicitSolver> solvers[] = {{"automatic", runtime::ImplicitSolver::automatic},
                                                       {"cg", runtime::ImplicitSolver::cg},
                                                       {"cholmod", runtime::ImplicitSolver::cholmod}};
constexpr Choice<bool> reference_bases[] = {{"smallest", false}, {"global", true}};
constexpr Choice<runtime::FilteredRotation> rotations[] = {{"element", runtime::FilteredRotation::element},
                                                           {"patch", runtime::FilteredRotation::patch},
                                                           {"corners", runtime::FilteredRotation::corners}};
constexpr Choice<runtime::ImplicitPreconditioner> preconditioners[] = {
    {"block-jacobi", runtime::ImplicitPreconditioner::block_jacobi},
    {"rest-frame", runtime::ImplicitPreconditioner::rest_frame},
    {"capacitance", runtime::ImplicitPreconditioner::capacitance}};

std::string show_bool(bool b) { return b ? "true" : "false"; }

template <std::size_t N>
std::string show_numbers(const std::array<double, N>& a) {
    std::string out;
    for (double x : a) {
        if (!out.empty())
            out += ' ';
        out += format_number(x);
    }
    return out;
}

// ---------------------------------------------------------------------------------------------
// Fixed sets: the runtime's own FixedSets, kept as the runtime scene setup of the tools always
// had them: the model's baked mask first (what stab-prep baked: scene sets and the mesh's own
// `fixed` array), then the box, the plane and the node list, all on one path.

runtime::FixedSet& add_fixed(Scene& s, runtime::Selection selection) {
    auto& fixed = s.runtime.fixed;
    if (fixed.empty()) {
        runtime::FixedSet mask;
        mask.selection = runtime::Selection::model_mask;
        fixed.push_back(mask);
    }
    if (selection == runtime::Selection::model_mask)
        return fixed.front();
    runtime::FixedSet set;
    set.selection = selection;
    set.path = fixed.front().path;
    fixed.push_back(set);
    return fixed.back();
}

void store_fixed_corners(Scene& s, runtime::Selection selection, const std::array<double, 6>& v) {
    auto& f = add_fixed(s, selection);
    f.a = {v[0], v[1], v[2]};
    f.b = {v[3], v[4], v[5]};
}

// ---------------------------------------------------------------------------------------------
// The table. Each `store` writes where the libraries read; each `show` reads the same field.
// Keys that go to both the bake and the runtime (dt, integrator, damping, threads) store both,
// so a baked model and the run of it cannot disagree on them.

const Key keys[] = {
    {"mesh", "file", "mesh", "mesh file (.vtu .vtk .msh .node/.ele .mesh), relative to the scene file", Arity::one,
     [](Scene& s, const Key&, const Value& v) { s.mesh = to_path(v); }},
    {"mesh", "scale", "mesh-scale", "factor on the mesh's coordinates, which the tools take in metres (0.001 for a mesh in mm)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) {
         const double x = to_double(k, v);
         if (!(x > 0))
             bad(v.where, k.file_key(), v.text, "expected a positive factor");
         s.mesh_scale = x;
     },
     [](const Scene& s) { return format_number(s.mesh_scale); }},
    {"material", "young-modulus", "young-modulus", "Young's modulus E, Pa", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.material.young_modulus = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.material.young_modulus); }},
    {"material", "poisson-ratio", "poisson-ratio", "Poisson ratio nu in (-1, 0.5)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.material.poisson_ratio = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.material.poisson_ratio); }},
    {"material", "density", "density", "density rho, kg/m^3", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.material.density = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.material.density); }},
    {"time", "dt", "dt", "time step, s (automatic: the step at which auto-filtered-fraction of the elements is filtered)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.dt = s.runtime.dt = to_double(k, v); },
     [](const Scene& s) { return s.bake.dt > 0 ? format_number(s.bake.dt) : std::string("automatic"); }},
    {"time", "realtime-step-cost", "realtime-step-cost", "expected compute time per step, s: without dt, dt = this (real time)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.realtime_step_cost = to_double(k, v); }},
    {"time", "integrator", "integrator",
     "symplectic-euler | stormer-verlet | fourth-order (c = 2, 2, sqrt(12); fourth-order: two stiffness products a step, docs/accuracy.md)",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.bake.integrator = s.runtime.integrator = to_choice(k, v, integrators); },
     [](const Scene& s) { return choice_name(s.bake.integrator, integrators); }},
    {"time", "damping", "damping", "mass-proportional damping alpha, 1/s", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.damping = s.runtime.damping = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.damping); }},
    {"time", "safety", "safety", "safety factor on the stable step, in (0, 1]", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.safety = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.safety); }},
    {"time", "duration", "duration", "simulated time, s (stab-run, stab-bench)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) {
         s.duration = to_double(k, v);
         s.duration_on_command_line = v.on_command_line();
     },
     [](const Scene& s) { return format_number(s.duration); }},
    {"bake", "auto-filtered-fraction", "auto-filtered-fraction", "without dt: fraction of elements to filter", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.auto_step.filtered_fraction = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.auto_step.filtered_fraction); }},
    {"bake", "treatment", "treatment",
     "implicit | class-constraints | modal-constraints | none | hybrid: what replaces the filtered stiffness (class-constraints is the paper's; hybrid: mass or implicit per element, certified by Lanczos, or by the element bound with selection element-bound)",
     Arity::one,
     [](Scene& s, const Key& k, const Value& v) { set_treatment(s, to_choice(k, v, treatments)); },
     [](const Scene& s) { return choice_name(s.bake.treatment, treatments); }, "implicit",
     "stab-bench measured it the most accurate on every sample, docs/accuracy.md"},
    {"bake", "selection", "selection", "element-bound | certified: which elements are filtered (element-bound is the paper's; treatment class-constraints selects it)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.selection = to_choice(k, v, selections); },
     [](const Scene& s) { return choice_name(s.bake.selection, selections); }, "certified",
     "the fewest elements a global Lanczos estimate certifies: 3 to 124 x fewer filtered and the fastest run at equal error on stab-bench's samples, docs/accuracy.md"},
    {"bake", "certify-margin", "certify-margin", "certified selection: accept a Lanczos estimate up to (1 - margin) x the limit", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.certify_margin = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.certify_margin); }},
    {"bake", "certify-max-elements", "certify-max-elements", "certified selection: above this many elements the element bound selects (0: any size)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) {
         const int n = to_int(k, v);
         if (n < 0)
             bad(v.where, k.file_key(), v.text, "must be >= 0 (0: any size)");
         s.bake.certify_max_elements = static_cast<std::size_t>(n);
     },
     [](const Scene& s) { return std::to_string(s.bake.certify_max_elements); }, "500000",
     "the certificate's Lanczos estimates grow faster than the mesh: one-thread bakes of 1.4 s at 1e5 tets, 15 s and 0.34 GB at 5.2e5, 40 s at 1.1e6 (docs/accuracy.md)"},
    {"bake", "hybrid-mass-limit", "hybrid-mass-limit", "treatment hybrid: an element gets mass instead of the implicit treatment when its corners' masses grow by at most this fraction (on the element bound: while no node's mass grows by more)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.hybrid_mass_limit = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bake.hybrid_mass_limit); }},
    {"bake", "reorient", "reorient", "true: swap two vertices of inverted tets instead of failing", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.validate.reorient = to_bool(k, v); },
     [](const Scene& s) { return show_bool(s.validate.reorient); }},
    {"loads", "gravity", "gravity", "gravity 'gx gy gz', m/s^2", Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.gravity = to_array<3>(k, v); },
     [](const Scene& s) { return show_numbers(s.runtime.gravity); }},
    {"loads", "weigh-added-mass", "weigh-added-mass", "treatment hybrid: true: gravity acts on the mass the bake added too (free fall exact); false: on the physical mass only (statics exact)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.weigh_added_mass = to_bool(k, v); },
     [](const Scene& s) { return show_bool(s.runtime.weigh_added_mass); }},
    {"loads", "force", "force", "nodal force 'node fx fy fz', N (repeatable)", Arity::repeatable,
     [](Scene& s, const Key& k, const Value& v) {
         const auto a = to_array<4>(k, v);
         if (a[0] < 0 || a[0] != std::floor(a[0])) bad(v.where, k.file_key(), v.text, "the node must be a non-negative integer");
         s.runtime.loads.push_back({static_cast<std::int32_t>(a[0]), {a[1], a[2], a[3]}});
     }},
    {"loads", "initial-velocity", "initial-velocity", "initial velocity 'vx vy vz', m/s", Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.initial_velocity = to_array<3>(k, v); },
     [](const Scene& s) { return show_numbers(s.runtime.initial_velocity); }},
    {"fixed", "box", "fixed-box", "fix the nodes inside 'xmin ymin zmin xmax ymax zmax', m", Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) { store_fixed_corners(s, runtime::Selection::box, to_array<6>(k, v)); }},
    {"fixed", "plane", "fixed-plane", "fix the nodes with (x - p).n <= 0: 'px py pz nx ny nz'", Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) {
         const auto p = to_array<6>(k, v);
         if (p[3] == 0 && p[4] == 0 && p[5] == 0) bad("scene", k.file_key(), "...", "the normal must not be zero");
         store_fixed_corners(s, runtime::Selection::half_space, p);
     }},
    {"fixed", "nodes", "fixed-nodes", "fix these node indices: 'i j k ...'", Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) {
         std::vector<std::int32_t> nodes;
         for (const auto& w : words(v.text)) {
             const int i = to_int(k, v, w);
             if (i < 0) bad(v.where, k.file_key(), v.text, "node indices are non-negative");
             nodes.push_back(i);
         }
         if (!nodes.empty()) add_fixed(s, runtime::Selection::nodes).nodes = std::move(nodes);
     }},
    {"fixed", "velocity", "fixed-velocity", "fixed nodes move with this velocity 'vx vy vz', m/s", Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) {
         const auto u = to_array<3>(k, v);
         add_fixed(s, runtime::Selection::model_mask);
         for (auto& f : s.runtime.fixed) f.path.velocity = u;
     },
     [](const Scene& s) { return show_numbers(s.runtime.fixed.empty() ? runtime::Vec3d{} : s.runtime.fixed.front().path.velocity); }},
    {"model", "corotational", "corotational", "true: warped (corotational) stiffness; false: linear", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.corotational = to_bool(k, v); },
     [](const Scene& s) { return show_bool(s.runtime.corotational); }},
    {"model", "filtered-rotation", "filtered-rotation",
     "corotational: the filtered elements' rotation, element | patch | corners (patch: the shape match of the element's neighbourhood; corners: of its own corners; docs/stability.md)",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.runtime.filtered_rotation = to_choice(k, v, rotations); },
     [](const Scene& s) { return choice_name(s.runtime.filtered_rotation, rotations); }},
    {"implicit", "scheme", "implicit-scheme",
     "implicit treatment: automatic | damped | midpoint | trapezoidal | backward (automatic: damped when c >= sqrt(2), midpoint with the fourth-order integrator, else trapezoidal; docs/accuracy.md)",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.runtime.implicit.scheme = to_choice(k, v, schemes); },
     [](const Scene& s) { return choice_name(s.runtime.implicit.scheme, schemes); }},
    {"implicit", "retention", "implicit-retention",
     "implicit treatment, damped scheme: the share of its energy a very stiff removed mode keeps per step, in (0, 1] (docs/stability.md)",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.runtime.implicit.retention = to_double(k, v); },
     [](const Scene& s) { return format_number(s.runtime.implicit.retention); }},
    {"implicit", "solver", "implicit-solver",
     "implicit treatment: automatic | cg | cholmod (automatic: CG, measured faster, and CHOLMOD if CG fails)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.implicit.solver = to_choice(k, v, solvers); },
     [](const Scene& s) { return choice_name(s.runtime.implicit.solver, solvers); }},
    {"implicit", "preconditioner", "implicit-preconditioner",
     "implicit treatment, CG: block-jacobi | rest-frame | capacitance (rest-frame: the rest-frame system factorised once; capacitance: a step's system inverted exactly through I + U^T M^-1 U; docs/accuracy.md)",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.runtime.implicit.preconditioner = to_choice(k, v, preconditioners); },
     [](const Scene& s) { return choice_name(s.runtime.implicit.preconditioner, preconditioners); }},
    {"implicit", "cg-tolerance", "implicit-cg-tolerance", "implicit treatment, CG: stop at this residual relative to the right-hand side's",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.runtime.implicit.cg_tolerance = to_double(k, v); },
     [](const Scene& s) { return format_number(s.runtime.implicit.cg_tolerance); }},
    {"implicit", "cg-max-iterations", "implicit-cg-iterations", "implicit treatment, CG: iteration cap per step", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.implicit.cg_max_iterations = to_int(k, v); },
     [](const Scene& s) { return std::to_string(s.runtime.implicit.cg_max_iterations); }},
    {"projection", "tolerance", "projection-tolerance", "fast projection: largest relative violation", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.projection.tolerance = to_double(k, v); },
     [](const Scene& s) { return format_number(s.runtime.projection.tolerance); }},
    {"projection", "max-iterations", "projection-iterations", "fast projection: iteration cap per step", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.runtime.projection.max_iterations = to_int(k, v); },
     [](const Scene& s) { return std::to_string(s.runtime.projection.max_iterations); }},
    {"output", "dir", "output-dir", "output folder (empty: next to the input)", Arity::one,
     [](Scene& s, const Key&, const Value& v) { s.output.dir = to_path(v); }},
    {"output", "every", "output-every", "stab-run: a frame every N steps (0: 60 frames per simulated second)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.output.every = to_int(k, v); },
     [](const Scene& s) { return std::to_string(s.output.every); }},
    {"run", "threads", "threads", "threads of the bake and the run (0: all)", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bake.threads = s.runtime.threads = to_int(k, v); },
     [](const Scene& s) { return std::to_string(s.runtime.threads); }, "0",
     "a tool has the machine to itself; an embedding program asks for threads"},
    {"cut", "plane", "cut-plane", "cut along a plane at a time: 't nx ny nz d' (n.X = d, rest coordinates; repeatable)", Arity::repeatable,
     [](Scene& s, const Key& k, const Value& v) {
         const auto a = to_array<5>(k, v);
         runtime::ScheduledCut c;
         c.time = a[0];
         c.plane.normal = {a[1], a[2], a[3]};
         c.plane.offset = a[4];
         if (a[1] == 0 && a[2] == 0 && a[3] == 0) bad(v.where, k.file_key(), v.text, "the plane's normal must not be zero");
         if (!s.runtime.cuts.empty() && c.time < s.runtime.cuts.back().time) bad(v.where, k.file_key(), v.text, "cuts must be given in order of time");
         s.runtime.cuts.push_back(c);
     }},
    {"cut", "plane-box", "cut-plane-box", "cut along a plane inside a box: 't nx ny nz d xmin ymin zmin xmax ymax zmax' (repeatable)",
     Arity::repeatable,
     [](Scene& s, const Key& k, const Value& v) {
         const auto a = to_array<11>(k, v);
         runtime::ScheduledCut c;
         c.time = a[0];
         c.plane.normal = {a[1], a[2], a[3]};
         c.plane.offset = a[4];
         c.plane.bounded = true;
         c.plane.box_min = {a[5], a[6], a[7]};
         c.plane.box_max = {a[8], a[9], a[10]};
         if (!(a[5] <= a[8] && a[6] <= a[9] && a[7] <= a[10])) bad(v.where, k.file_key(), v.text, "the box's minimum exceeds its maximum");
         if (a[1] == 0 && a[2] == 0 && a[3] == 0) bad(v.where, k.file_key(), v.text, "the plane's normal must not be zero");
         if (!s.runtime.cuts.empty() && c.time < s.runtime.cuts.back().time) bad(v.where, k.file_key(), v.text, "cuts must be given in order of time");
         s.runtime.cuts.push_back(c);
     }},
    {"cut", "blade", "cut-blade", "blade sample: 't ax ay az bx by bz', the blade segment at time t (repeatable, times increasing)",
     Arity::repeatable,
     [](Scene& s, const Key& k, const Value& v) {
         const auto a = to_array<7>(k, v);
         if (!s.runtime.blade.empty() && !(a[0] > s.runtime.blade.back().time))
             bad(v.where, k.file_key(), v.text, "blade sample times must increase strictly");
         s.runtime.blade.push_back({a[0], {a[1], a[2], a[3]}, {a[4], a[5], a[6]}});
     }},
    {"cut", "snap", "cut-snap", "snap distance relative to the typical edge, in [0, 0.1]", Arity::one,
     [](Scene& s, const Key& k, const Value& v) {
         s.runtime.cut.snap = to_double(k, v);
         if (!(s.runtime.cut.snap >= 0 && s.runtime.cut.snap <= 0.1)) bad(v.where, k.file_key(), v.text, "must be in [0, 0.1]");
     },
     [](const Scene& s) { return format_number(s.runtime.cut.snap); }},
    {"bench", "sweep", "sweep", "stab-bench: multiples of the element-bound step for the method's sweep (empty: 1 2 5 10 20; --quick: 2 10)",
     Arity::numbers,
     [](Scene& s, const Key& k, const Value& v) {
         for (const auto& w : words(v.text)) {
             const double f = to_double(k, v, w);
             if (!(f > 0)) bad(v.where, k.file_key(), v.text, "sweep factors must be positive");
             s.bench.sweep.push_back(f);
         }
         if (s.bench.sweep.empty()) bad(v.where, k.file_key(), v.text, "expected at least one factor");
     }},
    {"bench", "variants", "variants",
     "stab-bench: variant kinds to run, e.g. 'method implicit_certified' (empty: all; reference, reference_half, unfiltered_global and unfiltered_method_dt always run)",
     Arity::one,
     [](Scene& s, const Key& k, const Value& v) {
         s.bench.variants = words(v.text);
         if (s.bench.variants.empty()) bad(v.where, k.file_key(), v.text, "expected at least one variant kind");
     }},
    {"bench", "repeats", "repeats", "stab-bench: timed runs per variant, median reported", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bench.repeats = to_int(k, v); },
     [](const Scene& s) { return std::to_string(s.bench.repeats); }},
    {"bench", "samples", "samples", "stab-bench: common sample times over the duration", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bench.samples = to_int(k, v); },
     [](const Scene& s) { return std::to_string(s.bench.samples); }},
    {"bench", "reference-fraction", "reference-fraction", "stab-bench: reference dt / the reference basis", Arity::one,
     [](Scene& s, const Key& k, const Value& v) { s.bench.reference_fraction = to_double(k, v); },
     [](const Scene& s) { return format_number(s.bench.reference_fraction); }},
    {"bench", "reference-basis", "reference-basis",
     "stab-bench: smallest (the smallest of the global critical step and every variant's dt) | global (the global critical step alone; for meshes whose element bound is tiny)",
     Arity::one, [](Scene& s, const Key& k, const Value& v) { s.bench.reference_global = to_choice(k, v, reference_bases); },
     [](const Scene& s) { return choice_name(s.bench.reference_global, reference_bases); }},
};

}  // namespace

std::span<const Key> table() { return keys; }

const Key* find(std::string_view file_key) {
    for (const auto& k : keys)
        if (k.file_key() == file_key)
            return &k;
    return nullptr;
}

std::string format_number(double value) {
    // %g, unless a power of ten reads shorter (1e-4, not 0.0001; 1e4, not 10000): the way the
    // docs write settings. The exponent loses its padding (1e-6, not 1e-06).
    auto tidy = [](std::string t) {
        for (const char* from : {"e-0", "e+0", "e+"}) {
            const auto at = t.find(from);
            if (at != std::string::npos)
                t.replace(at, std::string_view(from).size(), from[1] == '-' ? "e-" : "e");
        }
        return t;
    };
    char text[32];
    std::snprintf(text, sizeof text, "%g", value);
    const std::string general = tidy(text);
    const double shown = std::strtod(text, nullptr);
    if (value == 0 || (std::abs(value) >= 1 && std::abs(value) < 1e4))
        return general;
    for (int digits = 0; digits <= 6; ++digits) {
        std::snprintf(text, sizeof text, "%.*e", digits, value);
        if (std::strtod(text, nullptr) != shown)
            continue;
        const std::string scientific = tidy(text);
        return scientific.size() < general.size() ? scientific : general;
    }
    return general;
}

std::string help(const Key& k, const Scene& defaults) {
    std::string out = k.help;
    if (!k.show)
        return out;
    out += " (default " + k.show(defaults);
    if (k.tool_default)
        out += "; the library's: " + k.show(Scene{}) + "; " + k.why;
    return out + ")";
}

void bad(const std::string& where, const std::string& file_key, const std::string& text,
         const std::string& why) {
    // On the command line the option as typed comes first: `--gravity (loads.gravity)`.
    std::string shown = file_key;
    if (where == "command line")
        if (const Key* k = find(file_key))
            shown = "--" + std::string(k->cli) + " (" + file_key + ")";
    throw UsageError(where + ": " + shown + " = '" + text + "': " + why);
}

}  // namespace stab::tools::scene_keys
