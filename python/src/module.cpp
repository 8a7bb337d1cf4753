// The Python module `stab` (docs/python.md): the bake from numpy arrays and the runtime, with
// numpy views of the state.
//
// Why it goes through the tools' common code: a bake from Python is meant to agree with
// stab-prep byte for byte, and a scene file means what it means to stab-run, so the module
// takes its bake defaults and scene parsing from there instead of keeping a second copy.

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <limits>
#include <mutex>
#include <optional>
#include <string>
#include <type_traits>
#include <vector>

#include "prepare.hpp"
#include "scene.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/core/log.hpp"
#include "stab/mesh/read.hpp"
#include "stab/runtime/simulation.hpp"

namespace py = pybind11;

namespace stab::python {
namespace {

// ---------------------------------------------------------------------------------------------
// Log messages become Python warnings. The libraries log from worker threads too, so the sink
// only queues; the queue is emptied into `warnings.warn` with the GIL held after each call.

std::mutex g_log_mutex;
std::vector<std::string> g_log_queue;

void install_log_sink() {
    set_log_sink([](LogLevel level, std::string_view message) {
        if (level != LogLevel::warning && level != LogLevel::error) return;
        std::lock_guard lock(g_log_mutex);
        if (g_log_queue.size() < 100) g_log_queue.emplace_back(message);
    });
}

void flush_warnings() {
    std::vector<std::string> messages;
    {
        std::lock_guard lock(g_log_mutex);
        messages.swap(g_log_queue);
    }
    for (const auto& m : messages)
        if (PyErr_WarnEx(PyExc_UserWarning, m.c_str(), 1) != 0) throw py::error_already_set();
}

// ---------------------------------------------------------------------------------------------
// Input arrays: checked here, so that a wrong shape, dtype or value is a stab.Error (a
// ValueError) naming the argument and never reaches the library.

py::array as_array(const py::handle& obj) {
    if (py::isinstance<py::array>(obj)) return py::reinterpret_borrow<py::array>(obj);
    return py::module_::import("numpy").attr("asarray")(obj).cast<py::array>();
}

std::string shape_text(const py::array& a) {
    std::string s = "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
    return s + (a.ndim() == 1 ? ",)" : ")");
}

std::string dtype_text(const py::array& a) { return py::str(a.dtype()).cast<std::string>(); }

/// A C-contiguous float64 array of shape (rows, 3) with finite values; rows > 0 unless allow_empty.
std::vector<double> vec3_rows(const py::handle& obj, const char* name, std::optional<py::ssize_t> rows = {}) {
    const auto a = as_array(obj);
    if (a.dtype().kind() != 'f' || a.itemsize() != 8)
        throw Error(std::string(name) + ": dtype " + dtype_text(a) + ", expected float64");
    if (a.ndim() != 2 || a.shape(1) != 3 || (rows ? a.shape(0) != *rows : a.shape(0) == 0))
        throw Error(std::string(name) + ": shape " + shape_text(a) + ", expected (" +
                    (rows ? std::to_string(*rows) : std::string("n > 0")) + ", 3)");
    const auto c = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!c) throw py::error_already_set();
    std::vector<double> out(c.data(), c.data() + c.size());
    for (std::size_t i = 0; i < out.size(); ++i)
        if (!std::isfinite(out[i]))
            throw Error(std::string(name) + ": row " + std::to_string(i / 3) + " is not finite (" +
                        std::to_string(out[i]) + ")");
    return out;
}

/// Tets: int32 or int64, shape (m, 4), every index in [0, nodes).
std::vector<std::array<std::int32_t, 4>> tet_rows(const py::handle& obj, std::size_t nodes) {
    const auto a = as_array(obj);
    if (a.dtype().kind() != 'i' || (a.itemsize() != 4 && a.itemsize() != 8))
        throw Error("tets: dtype " + dtype_text(a) + ", expected int32 or int64");
    if (a.ndim() != 2 || a.shape(1) != 4 || a.shape(0) == 0)
        throw Error("tets: shape " + shape_text(a) + ", expected (m > 0, 4)");
    const auto c = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!c) throw py::error_already_set();
    std::vector<std::array<std::int32_t, 4>> out(static_cast<std::size_t>(a.shape(0)));
    for (std::size_t e = 0; e < out.size(); ++e)
        for (std::size_t k = 0; k < 4; ++k) {
            const auto v = c.data()[4 * e + k];
            if (v < 0 || static_cast<std::uint64_t>(v) >= nodes)
                throw Error("tets: row " + std::to_string(e) + " refers to node " + std::to_string(v) +
                            ", but points has " + std::to_string(nodes) + " rows");
            out[e][k] = static_cast<std::int32_t>(v);
        }
    return out;
}

/// A node mask: bool or uint8 of shape (nodes,), values 0 or 1.
std::vector<std::uint8_t> node_mask(const py::handle& obj, std::size_t nodes) {
    const auto a = as_array(obj);
    const char kind = a.dtype().kind();
    if (!(kind == 'b' || (kind == 'u' && a.itemsize() == 1)))
        throw Error("fixed: dtype " + dtype_text(a) + ", expected a bool (or uint8) mask of the nodes");
    if (a.ndim() != 1 || static_cast<std::size_t>(a.shape(0)) != nodes)
        throw Error("fixed: shape " + shape_text(a) + ", expected (" + std::to_string(nodes) + ",)");
    const auto c = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>::ensure(a);
    if (!c) throw py::error_already_set();
    std::vector<std::uint8_t> out(c.data(), c.data() + c.size());
    for (std::size_t i = 0; i < out.size(); ++i)
        if (out[i] > 1) throw Error("fixed: entry " + std::to_string(i) + " is " + std::to_string(out[i]) + ", expected 0 or 1");
    return out;
}

template <std::size_t N>
std::array<double, N> fixed_values(const py::handle& obj, const std::string& name) {
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(as_array(obj));
    if (!a || a.ndim() != 1 || a.shape(0) != static_cast<py::ssize_t>(N)) {
        PyErr_Clear();
        throw Error(name + ": expected " + std::to_string(N) + " numbers");
    }
    std::array<double, N> out{};
    for (std::size_t i = 0; i < N; ++i) {
        out[i] = a.data()[i];
        if (!std::isfinite(out[i])) throw Error(name + ": entry " + std::to_string(i) + " is not finite");
    }
    return out;
}

runtime::Vec3d vec3(const py::handle& obj, const std::string& name) { return fixed_values<3>(obj, name); }

/// Read-only numpy view of `data` (no copy), kept alive by `owner`.
template <class T>
py::array view(const T* data, std::vector<py::ssize_t> shape, const py::handle& owner) {
    py::array a(py::dtype::of<T>(), std::move(shape), data, owner);
    py::detail::array_proxy(a.ptr())->flags &= ~py::detail::npy_api::NPY_ARRAY_WRITEABLE_;
    return a;
}

template <class T>
py::array view_rows(const std::vector<T>& v, py::ssize_t columns, const py::handle& owner) {
    const auto rows = static_cast<py::ssize_t>(v.size()) / columns;
    if (columns == 1) return view(v.data(), {rows}, owner);
    return view(v.data(), {rows, columns}, owner);
}

template <class E>
std::string enum_names(E count_like, std::string_view (*name)(E), int count) {
    (void)count_like;
    std::string s;
    for (int i = 0; i < count; ++i) s += (i ? ", " : "") + std::string(name(static_cast<E>(i)));
    return s;
}

/// An enumeration by its scene-file name ("class-constraints"; "class_constraints" too).
template <class E>
E parse_enum(const std::string& what, std::string text, std::string_view (*name)(E), int count) {
    std::replace(text.begin(), text.end(), '_', '-');
    for (int i = 0; i < count; ++i) {
        std::string n(name(static_cast<E>(i)));
        std::replace(n.begin(), n.end(), '_', '-');
        if (n == text) return static_cast<E>(i);
    }
    throw Error(what + ": '" + text + "' is not one of " + enum_names(E{}, name, count));
}

std::string_view integrator_text(Integrator i) {
    switch (i) {
        case Integrator::symplectic_euler: return "symplectic-euler";
        case Integrator::stormer_verlet: return "stormer-verlet";
        case Integrator::fourth_order: return "fourth-order";
    }
    return "unknown";
}

std::string_view filtered_treatment_text(runtime::FilteredTreatmentKind k) {
    switch (k) {
        case runtime::FilteredTreatmentKind::baked: return "baked";
        case runtime::FilteredTreatmentKind::rigid_projection: return "rigid-projection";
        case runtime::FilteredTreatmentKind::none: return "none";
        case runtime::FilteredTreatmentKind::implicit: return "implicit";
    }
    return "unknown";
}

std::string_view implicit_scheme_text(runtime::ImplicitScheme k) {
    switch (k) {
        case runtime::ImplicitScheme::automatic: return "automatic";
        case runtime::ImplicitScheme::midpoint: return "midpoint";
        case runtime::ImplicitScheme::trapezoidal: return "trapezoidal";
        case runtime::ImplicitScheme::backward: return "backward";
    }
    return "unknown";
}

std::string_view implicit_solver_text(runtime::ImplicitSolver k) {
    switch (k) {
        case runtime::ImplicitSolver::automatic: return "automatic";
        case runtime::ImplicitSolver::cholmod: return "cholmod";
        case runtime::ImplicitSolver::cg: return "cg";
    }
    return "unknown";
}

template <class T>
const char* type_text() {
    if constexpr (std::is_same_v<T, bool>) return "True or False";
    else if constexpr (std::is_same_v<T, std::string>) return "a string";
    else if constexpr (std::is_integral_v<T>) return "an integer";
    else if constexpr (std::is_floating_point_v<T>) return "a number";
    else return "a list of node indices";
}

/// kwargs[key] as T, or a stab.Error naming the setting.
template <class T>
T setting(const py::kwargs& kw, const std::string& what, const char* key) {
    try {
        return kw[key].cast<T>();
    } catch (const py::cast_error&) {
        throw Error(what + ": " + key + " = " + py::repr(kw[key]).cast<std::string>() + ", expected " + type_text<T>());
    }
}

std::string path_text(const py::handle& obj) {
    return py::str(py::module_::import("os").attr("fspath")(obj)).cast<std::string>();
}

// ---------------------------------------------------------------------------------------------
// Mesh and Model

struct Mesh {
    py::array points, tets, fixed;
    std::string source;
};

Mesh read_mesh(const py::object& path) {
    const auto file = path_text(path);
    TetMesh m;
    {
        py::gil_scoped_release release;
        m = mesh::read_mesh(file);
    }
    flush_warnings();
    Mesh out;
    out.source = m.source;
    py::array_t<double> p({static_cast<py::ssize_t>(m.points.size()), py::ssize_t{3}});
    for (std::size_t i = 0; i < m.points.size(); ++i)
        for (std::size_t k = 0; k < 3; ++k) p.mutable_data()[3 * i + k] = m.points[i][k];
    py::array_t<std::int32_t> t({static_cast<py::ssize_t>(m.tets.size()), py::ssize_t{4}});
    for (std::size_t e = 0; e < m.tets.size(); ++e)
        for (std::size_t k = 0; k < 4; ++k) t.mutable_data()[4 * e + k] = m.tets[e][k];
    out.points = p;
    out.tets = t;
    if (!m.fixed.empty()) {
        py::array_t<bool> f(static_cast<py::ssize_t>(m.fixed.size()));
        for (std::size_t i = 0; i < m.fixed.size(); ++i) f.mutable_data()[i] = m.fixed[i] != 0;
        out.fixed = f;
    } else {
        out.fixed = py::none();
    }
    return out;
}

struct Model {
    stab::Model model;
    std::optional<bake::Summary> summary;
    ElementMeasures measures;
    std::vector<double> dt_crit;

    explicit Model(stab::Model m) : model(std::move(m)) {
        // c/√ω²e as in the classified mesh's `dt_crit` (docs/mesh-formats.md)
        const double c = model.info.stability_radius;
        dt_crit.resize(model.omega2.size());
        for (std::size_t e = 0; e < dt_crit.size(); ++e)
            dt_crit[e] = model.omega2[e] > 0 ? c / std::sqrt(model.omega2[e]) : std::numeric_limits<double>::infinity();
    }
};

std::shared_ptr<Model> load_model(const py::object& path) {
    const auto file = path_text(path);
    cache::LoadResult r;
    {
        py::gil_scoped_release release;
        r = cache::read(file);
    }
    if (!r.ok()) throw Error(r.message);
    return std::make_shared<Model>(std::move(*r.model));
}

py::dict summary_dict(const bake::Summary& s) {
    py::dict d;
    d["nodes"] = s.nodes;
    d["tets"] = s.tets;
    py::dict per_class, filtered_per_class;
    for (int c = 0; c < shape_class_count; ++c) {
        const auto name = std::string(shape_class_name(static_cast<ShapeClass>(c)));
        per_class[name.c_str()] = s.per_class[static_cast<std::size_t>(c)];
        filtered_per_class[name.c_str()] = s.filtered_per_class[static_cast<std::size_t>(c)];
    }
    d["per_class"] = per_class;
    d["filtered_per_class"] = filtered_per_class;
    d["filtered_elements"] = s.filtered_elements;
    d["filtered_modes"] = s.filtered_modes;
    d["edge_constraints"] = s.edge_constraints;
    d["height_constraints"] = s.height_constraints;
    d["volume_constraints"] = s.volume_constraints;
    d["modal_constraints"] = s.modal_constraints;
    d["dt"] = s.dt;
    d["dt_automatic"] = s.dt_automatic;
    d["dt_critical_unfiltered"] = s.dt_critical_unfiltered;
    d["gain"] = s.gain;
    d["omega2_limit"] = s.omega2_limit;
    d["treatment"] = std::string(treatment_name(s.treatment));
    d["selection"] = std::string(selection_name(s.selection));
    d["candidates"] = s.candidates;
    d["necessary"] = s.necessary;
    d["certified_lambda"] = s.certified_lambda;
    d["global_lambda_unfiltered"] = s.global_lambda_unfiltered;
    d["lanczos_runs"] = s.lanczos_runs;
    return d;
}

const char* const bake_options[] = {"dt", "treatment", "selection", "fixed", "integrator", "damping", "safety",
                                    "auto_filtered_fraction", "certify_margin", "reorient", "threads"};

std::shared_ptr<Model> bake_arrays(const py::handle& points_obj, const py::handle& tets_obj, double young_modulus,
                                   double poisson_ratio, double density, const py::kwargs& options) {
    for (const auto& item : options) {
        const auto key = py::str(item.first).cast<std::string>();
        if (std::none_of(std::begin(bake_options), std::end(bake_options), [&](const char* k) { return key == k; })) {
            std::string known;
            for (const char* k : bake_options) known += (known.empty() ? "" : ", ") + std::string(k);
            throw Error("bake: unknown option '" + key + "' (options: young_modulus, poisson_ratio, density, " + known + ")");
        }
    }
    auto given = [&](const char* k) { return options.contains(k) && !options[k].is_none(); };

    // stab-prep's defaults: a default tools::Scene, with what the call gives on top.
    tools::Scene scene = tools::default_scene();
    try {
    scene.bake.material = {young_modulus, poisson_ratio, density};
    if (given("dt")) scene.bake.dt = setting<double>(options, "bake", "dt");
    if (given("treatment"))
        scene.bake.treatment = parse_enum("bake: treatment", setting<std::string>(options, "bake", "treatment"), treatment_name, treatment_count);
    if (given("selection"))
        scene.bake.selection = parse_enum("bake: selection", setting<std::string>(options, "bake", "selection"), selection_name, selection_count);
    if (given("integrator"))
        scene.bake.integrator = parse_enum("bake: integrator", setting<std::string>(options, "bake", "integrator"), integrator_text, 3);
    if (given("damping")) scene.bake.damping = setting<double>(options, "bake", "damping");
    if (given("safety")) scene.bake.safety = setting<double>(options, "bake", "safety");
    if (given("auto_filtered_fraction")) scene.bake.auto_step.filtered_fraction = setting<double>(options, "bake", "auto_filtered_fraction");
    if (given("certify_margin")) scene.bake.certify_margin = setting<double>(options, "bake", "certify_margin");
    if (given("reorient")) scene.validate.reorient = setting<bool>(options, "bake", "reorient");
    if (given("threads")) scene.bake.threads = setting<int>(options, "bake", "threads");
    } catch (const py::cast_error& e) {
        throw Error(std::string("bake: an option has the wrong type: ") + e.what());
    }
    if (given("dt") && !(scene.bake.dt > 0)) throw Error("bake: dt = " + std::to_string(scene.bake.dt) + " s, expected > 0 (or None to choose one)");
    const auto settings = tools::bake_settings(scene);

    TetMesh mesh;
    mesh.source = "<numpy>";
    const auto pts = vec3_rows(points_obj, "points");
    mesh.points.resize(pts.size() / 3);
    for (std::size_t i = 0; i < mesh.points.size(); ++i) mesh.points[i] = {pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]};
    mesh.tets = tet_rows(tets_obj, mesh.points.size());
    std::vector<std::uint8_t> mask;
    if (given("fixed")) mask = node_mask(options["fixed"], mesh.points.size());

    bake::Summary summary;
    ElementMeasures measures;
    stab::Model model;
    {
        py::gil_scoped_release release;
        const auto report = bake::validate(mesh, scene.validate);
        for (const auto& w : report.warnings) log(LogLevel::warning, w);
        if (report.reoriented) log(LogLevel::warning, std::to_string(report.reoriented) + " inverted tets reoriented");
        // as stab-prep: a mask that fixes nothing bakes no mask
        if (std::any_of(mask.begin(), mask.end(), [](auto f) { return f != 0; })) mesh.fixed = mask;
        model = bake::bake(mesh, settings, &summary, &measures);
    }
    auto out = std::make_shared<Model>(std::move(model));
    out->summary = summary;
    out->measures = std::move(measures);
    flush_warnings();
    return out;
}

std::shared_ptr<Model> bake_scene(const py::object& path) {
    const auto file = path_text(path);
    const char* argv[] = {"stab", "--scene", file.c_str()};
    std::string positional;
    auto scene = tools::parse_command_line(tools::Tool::prep, 3, argv, positional);
    if (!scene) throw Error(file + ": not a scene");
    tools::Prepared p;
    {
        py::gil_scoped_release release;
        p = tools::prepare(*scene);
    }
    auto out = std::make_shared<Model>(std::move(p.model));
    out->summary = p.summary;
    out->measures = std::move(p.measures);
    flush_warnings();
    return out;
}

// ---------------------------------------------------------------------------------------------
// Simulation

struct Simulation;

/// The owner of positions/velocities views: while one lives, the simulation knows that numpy
/// arrays point into its state (a cut, which reallocates the state, is then refused).
struct StateViewOwner {
    py::object simulation;
    Simulation* sim;
    StateViewOwner(py::object o, Simulation* s);
    ~StateViewOwner();
    StateViewOwner(const StateViewOwner&) = delete;
    StateViewOwner& operator=(const StateViewOwner&) = delete;
};

struct Simulation {
    std::optional<runtime::Simulation> sim;
    std::atomic<bool> busy{false};
    int live_views = 0;  // guarded by the GIL
    bool scheduled_cuts = false;

    /// Held by every call that touches the simulation: a second thread gets a clear error
    /// instead of a data race while advance() runs without the GIL.
    struct Guard {
        Simulation& s;
        explicit Guard(Simulation& sim) : s(sim) {
            bool expected = false;
            if (!s.busy.compare_exchange_strong(expected, true))
                throw Error("this Simulation is busy in advance() or step() on another thread; "
                            "a simulation is stepped by one thread at a time");
        }
        ~Guard() { s.busy.store(false); }
    };

    runtime::Simulation& get() { return *sim; }

    void refuse_cut_with_views(const char* what) const {
        if (live_views > 0)
            throw Error(std::string(what) + ": a cut reallocates the state, and " + std::to_string(live_views) +
                        " positions/velocities view(s) of this simulation are still alive; delete them "
                        "(or keep copies, np.array(sim.positions)) first");
    }
};

StateViewOwner::StateViewOwner(py::object o, Simulation* s) : simulation(std::move(o)), sim(s) { ++sim->live_views; }
StateViewOwner::~StateViewOwner() { --sim->live_views; }

py::array state_view(const py::object& self, bool velocities) {
    auto& s = self.cast<Simulation&>();
    Simulation::Guard guard(s);
    const auto span = velocities ? s.get().velocities() : s.get().positions();
    auto owner = py::cast(new StateViewOwner(self, &s), py::return_value_policy::take_ownership);
    return view(span.data(), {static_cast<py::ssize_t>(span.size() / 3), py::ssize_t{3}}, owner);
}

const char* const scene_options[] = {
    "integrator", "dt", "force_dt", "damping", "gravity", "initial_velocity", "initial_angular_velocity",
    "corotational", "rotation_iterations", "filtered_treatment", "threads", "fixed_box", "fixed_plane",
    "fixed_nodes", "fixed_velocity", "loads", "projection_tolerance", "projection_max_iterations",
    "implicit_scheme", "implicit_solver", "implicit_cg_tolerance", "implicit_cg_max_iterations", "cut_snap",
    "cut_filter", "energy_factor", "check_interval"};

/// The runtime's Scene defaults (or a scene file's settings) with the keyword arguments on top.
runtime::Scene make_scene(const py::object& scene_file, const py::kwargs& kw) {
    for (const auto& item : kw) {
        const auto key = py::str(item.first).cast<std::string>();
        if (std::none_of(std::begin(scene_options), std::end(scene_options), [&](const char* k) { return key == k; })) {
            std::string known;
            for (const char* k : scene_options) known += (known.empty() ? "" : ", ") + std::string(k);
            throw Error("Simulation: unknown scene setting '" + key + "' (settings: " + known + ")");
        }
    }
    runtime::Scene r;
    if (!scene_file.is_none()) {
        const auto file = path_text(scene_file);
        const char* argv[] = {"stab", "--scene", file.c_str()};
        std::string positional;
        const auto parsed = tools::parse_command_line(tools::Tool::run, 3, argv, positional);
        if (!parsed) throw Error(file + ": not a scene");
        r = parsed->runtime;
    }
    auto given = [&](const char* k) { return kw.contains(k) && !kw[k].is_none(); };
    auto get = [&](const char* k) { return kw[k]; };
    try {
        if (given("integrator"))
            r.integrator = parse_enum("Simulation: integrator", setting<std::string>(kw, "Simulation", "integrator"), integrator_text, 3);
        if (given("dt")) r.dt = setting<double>(kw, "Simulation", "dt");
        if (given("force_dt")) r.force_dt = setting<bool>(kw, "Simulation", "force_dt");
        if (given("damping")) r.damping = setting<double>(kw, "Simulation", "damping");
        if (given("gravity")) r.gravity = vec3(get("gravity"), "gravity");
        if (given("initial_velocity")) r.initial_velocity = vec3(get("initial_velocity"), "initial_velocity");
        if (given("initial_angular_velocity"))
            r.initial_angular_velocity = vec3(get("initial_angular_velocity"), "initial_angular_velocity");
        if (given("corotational")) r.corotational = setting<bool>(kw, "Simulation", "corotational");
        if (given("rotation_iterations")) r.rotation_iterations = setting<int>(kw, "Simulation", "rotation_iterations");
        if (given("filtered_treatment"))
            r.filtered_treatment = parse_enum("Simulation: filtered_treatment", setting<std::string>(kw, "Simulation", "filtered_treatment"),
                                              filtered_treatment_text, 4);
        if (given("threads")) r.threads = setting<int>(kw, "Simulation", "threads");
        if (given("projection_tolerance")) r.projection.tolerance = setting<double>(kw, "Simulation", "projection_tolerance");
        if (given("projection_max_iterations")) r.projection.max_iterations = setting<int>(kw, "Simulation", "projection_max_iterations");
        if (given("implicit_scheme"))
            r.implicit.scheme = parse_enum("Simulation: implicit_scheme", setting<std::string>(kw, "Simulation", "implicit_scheme"),
                                           implicit_scheme_text, 4);
        if (given("implicit_solver"))
            r.implicit.solver = parse_enum("Simulation: implicit_solver", setting<std::string>(kw, "Simulation", "implicit_solver"),
                                           implicit_solver_text, 3);
        if (given("implicit_cg_tolerance")) r.implicit.cg_tolerance = setting<double>(kw, "Simulation", "implicit_cg_tolerance");
        if (given("implicit_cg_max_iterations")) r.implicit.cg_max_iterations = setting<int>(kw, "Simulation", "implicit_cg_max_iterations");
        if (given("cut_snap")) r.cut.snap = setting<double>(kw, "Simulation", "cut_snap");
        if (given("cut_filter")) r.cut.filter = setting<bool>(kw, "Simulation", "cut_filter");
        if (given("energy_factor")) r.health.energy_factor = setting<double>(kw, "Simulation", "energy_factor");
        if (given("check_interval")) r.health.check_interval = setting<int>(kw, "Simulation", "check_interval");
        if (given("loads")) {
            r.loads.clear();
            for (const auto& l : get("loads")) {
                const auto pair = py::reinterpret_borrow<py::sequence>(l);
                if (pair.size() != 2) throw Error("loads: each load is (node, (fx, fy, fz))");
                std::int32_t node = 0;
                try {
                    node = pair[0].cast<std::int32_t>();
                } catch (const py::cast_error&) {
                    throw Error("loads: node " + py::repr(pair[0]).cast<std::string>() + " is not a node index");
                }
                r.loads.push_back({node, vec3(pair[1], "loads: force")});
            }
        }
        if (given("fixed_box") || given("fixed_plane") || given("fixed_nodes")) {
            // as stab-run: the model's baked mask always, then the sets given here
            runtime::Path path;
            if (given("fixed_velocity")) path.velocity = vec3(get("fixed_velocity"), "fixed_velocity");
            r.fixed.clear();
            runtime::FixedSet mask;
            mask.selection = runtime::Selection::model_mask;
            mask.path = path;
            r.fixed.push_back(mask);
            if (given("fixed_box")) {
                const auto b = fixed_values<6>(get("fixed_box"), "fixed_box");
                runtime::FixedSet f;
                f.selection = runtime::Selection::box;
                f.a = {b[0], b[1], b[2]};
                f.b = {b[3], b[4], b[5]};
                f.path = path;
                r.fixed.push_back(f);
            }
            if (given("fixed_plane")) {
                const auto p = fixed_values<6>(get("fixed_plane"), "fixed_plane");
                runtime::FixedSet f;
                f.selection = runtime::Selection::half_space;
                f.a = {p[0], p[1], p[2]};
                f.b = {p[3], p[4], p[5]};
                f.path = path;
                r.fixed.push_back(f);
            }
            if (given("fixed_nodes")) {
                runtime::FixedSet f;
                f.selection = runtime::Selection::nodes;
                f.nodes = setting<std::vector<std::int32_t>>(kw, "Simulation", "fixed_nodes");
                f.path = path;
                r.fixed.push_back(f);
            }
        } else if (given("fixed_velocity")) {
            throw Error("fixed_velocity: give the fixed nodes too (fixed_box, fixed_plane or fixed_nodes)");
        }
    } catch (const py::cast_error& e) {
        throw Error(std::string("Simulation: a scene setting has the wrong type: ") + e.what());
    }
    return r;
}

std::string runtime_message(const runtime::Error& e) {
    return std::string(runtime::error_code_name(e.code)) + ": " + e.message;
}

void init_simulation(Simulation& self, const py::object& model_or_path, const py::object& scene_file, const py::kwargs& kw) {
    const auto scene = make_scene(scene_file, kw);
    std::optional<runtime::Result<runtime::Simulation>> r;
    if (py::isinstance<Model>(model_or_path)) {
        auto copy = model_or_path.cast<const Model&>().model;
        py::gil_scoped_release release;
        r.emplace(runtime::Simulation::create(std::move(copy), scene));
    } else {
        const auto file = path_text(model_or_path);
        py::gil_scoped_release release;
        r.emplace(runtime::Simulation::load(file, scene));
    }
    flush_warnings();
    if (!r->ok()) throw Error(runtime_message(r->error()));
    self.sim.emplace(std::move(*r).value());
    self.scheduled_cuts = !scene.cuts.empty() || !scene.blade.empty();
}

runtime::StepStatus advance(Simulation& self, std::int64_t count) {
    if (count < 0) throw Error("advance: count = " + std::to_string(count) + ", expected >= 0");
    Simulation::Guard guard(self);
    if (self.scheduled_cuts) self.refuse_cut_with_views("advance (the scene schedules cuts)");
    // In chunks, so that Ctrl-C reaches a long run; the chunks return what one call would.
    constexpr std::int64_t chunk = 1000;
    auto result = runtime::StepStatus::ok;
    for (std::int64_t done = 0; done < count;) {
        const auto n = std::min(chunk, count - done);
        runtime::StepStatus st;
        {
            py::gil_scoped_release release;
            st = self.get().advance(n);
        }
        done += n;
        flush_warnings();
        if (runtime::is_failure(st)) return st;
        if (st == runtime::StepStatus::projection_not_converged) result = st;
        if (done < count && PyErr_CheckSignals() != 0) throw py::error_already_set();
    }
    return result;
}

std::vector<double> state_input(Simulation& self, const py::handle& obj, const char* name) {
    return vec3_rows(obj, name, static_cast<py::ssize_t>(self.get().node_count()));
}

py::object cut(Simulation& self, const py::object& normal, double offset, const py::object& box,
               const py::object& triangle) {
    Simulation::Guard guard(self);
    self.refuse_cut_with_views("cut");
    if (normal.is_none() == triangle.is_none()) throw Error("cut: give either normal (and offset, box) or triangle");
    std::optional<runtime::Result<runtime::CutReport>> r;
    if (!normal.is_none()) {
        runtime::CutPlane plane;
        plane.normal = vec3(normal, "cut: normal");
        if (!std::isfinite(offset)) throw Error("cut: offset is not finite");
        plane.offset = offset;
        if (!box.is_none()) {
            const auto b = fixed_values<6>(box, "cut: box");
            plane.bounded = true;
            plane.box_min = {b[0], b[1], b[2]};
            plane.box_max = {b[3], b[4], b[5]};
        }
        py::gil_scoped_release release;
        r.emplace(self.get().cut(plane));
    } else {
        const auto rows = fixed_values<9>(as_array(triangle).attr("reshape")(-1), "cut: triangle");
        runtime::CutTriangle t;
        t.a = {rows[0], rows[1], rows[2]};
        t.b = {rows[3], rows[4], rows[5]};
        t.c = {rows[6], rows[7], rows[8]};
        py::gil_scoped_release release;
        r.emplace(self.get().cut(t));
    }
    flush_warnings();
    if (!r->ok()) throw Error(runtime_message(r->error()));
    return py::cast(r->value());
}

py::dict phases_dict(const runtime::Phases& p) {
    py::dict d;
    d["rotation"] = p.rotation;
    d["matrix_free_forces"] = p.matrix_free_forces;
    d["filtered_forces"] = p.filtered_forces;
    d["external_forces"] = p.external_forces;
    d["damping"] = p.damping;
    d["prescribed_motion"] = p.prescribed_motion;
    d["projection"] = p.projection;
    d["implicit"] = p.implicit;
    d["cholmod"] = p.cholmod;
    d["threads"] = p.threads;
    return d;
}

}  // namespace

void define_module(py::module_& m) {
    m.doc() = "stab: modal filtering for explicit FEM of tetrahedral meshes (docs/python.md)";
    m.attr("__version__") = STAB_VERSION;
    install_log_sink();
    py::register_exception<stab::Error>(m, "Error", PyExc_ValueError);

    py::enum_<runtime::StepStatus>(m, "StepStatus", "Outcome of a step (docs/runtime.md)")
        .value("ok", runtime::StepStatus::ok)
        .value("projection_not_converged", runtime::StepStatus::projection_not_converged)
        .value("projection_failed", runtime::StepStatus::projection_failed)
        .value("non_finite", runtime::StepStatus::non_finite)
        .value("energy_blow_up", runtime::StepStatus::energy_blow_up)
        .value("cut_failed", runtime::StepStatus::cut_failed)
        .def_property_readonly("failed", [](runtime::StepStatus s) { return runtime::is_failure(s); },
                               "True for the statuses after which the state can no longer be trusted");

    py::class_<Mesh>(m, "Mesh", "A tetrahedral mesh as read from a file")
        .def_readonly("points", &Mesh::points, "(n, 3) float64, m")
        .def_readonly("tets", &Mesh::tets, "(m, 4) int32, positively oriented node indices")
        .def_readonly("fixed", &Mesh::fixed, "(n,) bool from the file's `fixed` array, or None")
        .def_readonly("source", &Mesh::source)
        .def("__repr__", [](const Mesh& me) {
            return "<stab.Mesh " + me.source + ": " + std::to_string(me.points.shape(0)) + " nodes, " +
                   std::to_string(me.tets.shape(0)) + " tets>";
        });
    m.def("read_mesh", &read_mesh, py::arg("path"),
          "Read a .vtu, .vtk, .msh, .node/.ele or .mesh file (docs/mesh-formats.md)");
    m.def("supported_mesh_extensions", &mesh::supported_mesh_extensions);

    auto model_class = py::class_<Model, std::shared_ptr<Model>>(m, "Model", "A baked model (what a .stab cache holds)");
    auto arr = [&](const char* name, auto member, py::ssize_t columns, const char* doc) {
        model_class.def_property_readonly(
            name, [member, columns](py::object self) {
                auto& me = self.cast<Model&>();
                return view_rows(member(me), columns, self);
            },
            doc);
    };
    arr("rest_positions", [](Model& me) -> auto& { return me.model.rest_positions; }, 3, "(n, 3) float64, m");
    arr("tets", [](Model& me) -> auto& { return me.model.tets; }, 4, "(m, 4) int32");
    arr("node_mass", [](Model& me) -> auto& { return me.model.node_mass; }, 1, "(n,) float64, kg");
    arr("shape_class", [](Model& me) -> auto& { return me.model.shape_class; }, 1,
        "(m,) uint8 shape-class codes (stab.shape_class_names)");
    arr("omega2_max", [](Model& me) -> auto& { return me.model.omega2; }, 1,
        "(m,) float64, 1/s²: λmax(Ke)/me of the unfiltered element");
    arr("dt_crit", [](Model& me) -> auto& { return me.dt_crit; }, 1, "(m,) float64, s: c/√omega2_max");
    arr("filtered_modes", [](Model& me) -> auto& { return me.model.filtered_modes; }, 1, "(m,) uint8 clamped modes");
    arr("constraint_kind", [](Model& me) -> auto& { return me.model.constraint_kind; }, 1,
        "(m,) uint8 constraint-kind codes (stab.constraint_kind_names)");
    arr("filtered", [](Model& me) -> auto& { return me.model.filtered; }, 1, "(k,) int32 filtered element indices");
    arr("edge_nodes", [](Model& me) -> auto& { return me.model.edge_nodes; }, 2, "(e, 2) int32");
    arr("edge_rest", [](Model& me) -> auto& { return me.model.edge_rest; }, 1, "(e,) float64, l0², m²");
    arr("height_nodes", [](Model& me) -> auto& { return me.model.height_nodes; }, 4, "(h, 4) int32");
    arr("height_rest", [](Model& me) -> auto& { return me.model.height_rest; }, 1, "(h,) float64, h0², m²");
    arr("volume_nodes", [](Model& me) -> auto& { return me.model.volume_nodes; }, 4, "(v, 4) int32");
    arr("volume_rest", [](Model& me) -> auto& { return me.model.volume_rest; }, 1, "(v,) float64, 6 V0, m³");
    arr("modal_element", [](Model& me) -> auto& { return me.model.modal_element; }, 1, "(q,) int32");
    arr("modal_vectors", [](Model& me) -> auto& { return me.model.modal_vectors; }, 12, "(q, 12) float64");
    arr("fixed", [](Model& me) -> auto& { return me.model.fixed; }, 1, "(n,) uint8 baked fixed mask, or empty");
    arr("volume", [](Model& me) -> auto& { return me.measures.volume; }, 1, "(m,) float64, m³ (baked here; else empty)");
    arr("min_dihedral_deg", [](Model& me) -> auto& { return me.measures.min_dihedral_deg; }, 1, "(m,) (baked here)");
    arr("max_dihedral_deg", [](Model& me) -> auto& { return me.measures.max_dihedral_deg; }, 1, "(m,) (baked here)");
    arr("edge_ratio", [](Model& me) -> auto& { return me.measures.edge_ratio; }, 1, "(m,) (baked here)");
    model_class
        .def_property_readonly("filtered_stiffness",
                               [](py::object self) {
                                   auto& me = self.cast<Model&>();
                                   const auto k = static_cast<py::ssize_t>(me.model.filtered_stiffness.size() / 144);
                                   return view(me.model.filtered_stiffness.data(), {k, 12, 12}, self);
                               },
                               "(k, 12, 12) float64, K'e in the rest frame, N/m")
        .def_property_readonly("node_count", [](const Model& me) { return me.model.node_count(); })
        .def_property_readonly("tet_count", [](const Model& me) { return me.model.tet_count(); })
        .def_property_readonly("dt", [](const Model& me) { return me.model.info.dt; }, "s, the step it was filtered for")
        .def_property_readonly("young_modulus", [](const Model& me) { return me.model.info.material.young_modulus; })
        .def_property_readonly("poisson_ratio", [](const Model& me) { return me.model.info.material.poisson_ratio; })
        .def_property_readonly("density", [](const Model& me) { return me.model.info.material.density; })
        .def_property_readonly("stability_radius", [](const Model& me) { return me.model.info.stability_radius; })
        .def_property_readonly("safety", [](const Model& me) { return me.model.info.safety; })
        .def_property_readonly("omega2_limit", [](const Model& me) { return me.model.info.omega2_limit; }, "1/s²")
        .def_property_readonly("typical_edge", [](const Model& me) { return me.model.info.typical_edge; }, "m")
        .def_property_readonly("treatment", [](const Model& me) { return std::string(treatment_name(me.model.info.treatment)); })
        .def_property_readonly("selection", [](const Model& me) { return std::string(selection_name(me.model.info.selection)); })
        .def_property_readonly("certified_lambda", [](const Model& me) { return me.model.info.certified_lambda; })
        .def_property_readonly("mesh_hash", [](const Model& me) { return me.model.info.mesh_hash; })
        .def_property_readonly("settings_hash", [](const Model& me) { return me.model.info.settings_hash; })
        .def_property_readonly("summary",
                               [](const Model& me) -> py::object {
                                   if (!me.summary) return py::none();
                                   return summary_dict(*me.summary);
                               },
                               "what the bake found (as stab-prep's summary), or None for a loaded cache")
        .def("save",
             [](const Model& me, const py::object& path) {
                 const auto file = path_text(path);
                 py::gil_scoped_release release;
                 cache::write(file, me.model);
             },
             py::arg("path"), "Write the .stab cache (atomically)")
        .def("to_bytes",
             [](const Model& me) {
                 const auto bytes = cache::serialize(me.model);
                 return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
             },
             "The bytes save() writes")
        .def("__repr__", [](const Model& me) {
            return "<stab.Model " + std::to_string(me.model.tet_count()) + " tets, " + std::to_string(me.model.node_count()) +
                   " nodes, dt " + std::to_string(me.model.info.dt) + " s, " + std::to_string(me.model.filtered.size()) +
                   " filtered, " + std::string(treatment_name(me.model.info.treatment)) + ">";
        });

    py::list class_names, kind_names;
    for (int c = 0; c < shape_class_count; ++c) class_names.append(std::string(shape_class_name(static_cast<ShapeClass>(c))));
    for (int c = 0; c < constraint_kind_count; ++c)
        kind_names.append(std::string(constraint_kind_name(static_cast<ConstraintKind>(c))));
    m.attr("shape_class_names") = py::tuple(class_names);
    m.attr("constraint_kind_names") = py::tuple(kind_names);

    m.def("load_model", &load_model, py::arg("path"), "Load a .stab cache");
    m.def(
        "bake",
        [](const py::object& points, const py::object& tets, double young_modulus, double poisson_ratio, double density,
           const py::kwargs& options) { return bake_arrays(points, tets, young_modulus, poisson_ratio, density, options); },
        py::arg("points"), py::arg("tets"), py::kw_only(), py::arg("young_modulus"), py::arg("poisson_ratio"),
        py::arg("density"),
        "bake(points, tets, *, young_modulus, poisson_ratio, density, dt=None, treatment=..., selection=..., "
        "fixed=None, integrator=..., damping=..., safety=..., auto_filtered_fraction=..., certify_margin=..., "
        "reorient=False, threads=...)\n\nValidate and bake a mesh from numpy arrays, as stab-prep does; the "
        "options left out take stab-prep's defaults (docs/stab-prep.md).");
    m.def("bake_scene", &bake_scene, py::arg("path"), "Bake a scene file's mesh exactly as stab-prep --scene does");

    py::class_<runtime::PhaseTimes>(m, "PhaseTimes", "Wall time of the phases, s")
        .def_readonly("forces", &runtime::PhaseTimes::forces)
        .def_readonly("integrate", &runtime::PhaseTimes::integrate)
        .def_readonly("treatment", &runtime::PhaseTimes::treatment)
        .def_readonly("health", &runtime::PhaseTimes::health)
        .def_readonly("total", &runtime::PhaseTimes::total);
    py::class_<runtime::StepStats>(m, "StepStats", "Statistics of one step")
        .def_readonly("status", &runtime::StepStats::status)
        .def_readonly("projection_iterations", &runtime::StepStats::projection_iterations)
        .def_readonly("projection_factorizations", &runtime::StepStats::projection_factorizations)
        .def_readonly("projection_converged", &runtime::StepStats::projection_converged)
        .def_readonly("max_violation", &runtime::StepStats::max_violation)
        .def_readonly("kinetic_energy", &runtime::StepStats::kinetic_energy)
        .def_readonly("added_kinetic_energy", &runtime::StepStats::added_kinetic_energy)
        .def_readonly("elastic_energy", &runtime::StepStats::elastic_energy)
        .def_readonly("energy_bound", &runtime::StepStats::energy_bound)
        .def_readonly("times", &runtime::StepStats::times);
    py::class_<runtime::RunStats>(m, "RunStats", "Totals over all steps")
        .def_readonly("steps", &runtime::RunStats::steps)
        .def_readonly("projection_iterations", &runtime::RunStats::projection_iterations)
        .def_readonly("projection_factorizations", &runtime::RunStats::projection_factorizations)
        .def_readonly("projection_not_converged", &runtime::RunStats::projection_not_converged)
        .def_readonly("max_violation", &runtime::RunStats::max_violation)
        .def_readonly("times", &runtime::RunStats::times);
    py::class_<runtime::Simulation::Energy>(m, "Energy", "Mechanical energy, J")
        .def_readonly("kinetic", &runtime::Simulation::Energy::kinetic)
        .def_readonly("added_kinetic", &runtime::Simulation::Energy::added_kinetic)
        .def_readonly("elastic", &runtime::Simulation::Energy::elastic)
        .def_readonly("potential", &runtime::Simulation::Energy::potential)
        .def_property_readonly("total", [](const runtime::Simulation::Energy& e) {
            return e.kinetic + e.added_kinetic + e.elastic + e.potential;
        });
    py::class_<runtime::CutReport>(m, "CutReport", "What one cut did (docs/cutting.md)")
        .def_readonly("crossed_elements", &runtime::CutReport::crossed_elements)
        .def_readonly("new_elements", &runtime::CutReport::new_elements)
        .def_readonly("edge_nodes", &runtime::CutReport::edge_nodes)
        .def_readonly("duplicated_nodes", &runtime::CutReport::duplicated_nodes)
        .def_readonly("separated_faces", &runtime::CutReport::separated_faces)
        .def_readonly("rebaked_elements", &runtime::CutReport::rebaked_elements)
        .def_readonly("newly_filtered", &runtime::CutReport::newly_filtered)
        .def_readonly("filtered_elements", &runtime::CutReport::filtered_elements)
        .def_readonly("constraints", &runtime::CutReport::constraints)
        .def_readonly("treatment_rebuilt", &runtime::CutReport::treatment_rebuilt)
        .def_readonly("omega2_max_unfiltered", &runtime::CutReport::omega2_max_unfiltered);

    py::class_<StateViewOwner>(m, "_StateViewOwner");

    py::class_<Simulation>(m, "Simulation", "A model stepped in a scene (docs/python.md, docs/runtime.md)")
        .def(py::init([](const py::object& model, const py::object& scene, const py::kwargs& kw) {
                 auto s = std::make_unique<Simulation>();
                 init_simulation(*s, model, scene, kw);
                 return s;
             }),
             py::arg("model"), py::arg("scene") = py::none(),
             "Simulation(model, scene=None, **settings): model is a stab.Model or a .stab path; scene a scene "
             "file (read as stab-run reads it) or None (the runtime's defaults); keyword settings go on top.")
        .def("step",
             [](Simulation& s) {
                 Simulation::Guard guard(s);
                 if (s.scheduled_cuts) s.refuse_cut_with_views("step (the scene schedules cuts)");
                 runtime::StepStatus st;
                 {
                     py::gil_scoped_release release;
                     st = s.get().step();
                 }
                 flush_warnings();
                 return st;
             },
             "One step; returns its StepStatus")
        .def("advance", &advance, py::arg("count"),
             "count steps without the GIL; stops at the first failure and returns its status")
        .def_property_readonly("positions", [](py::object self) { return state_view(self, false); },
                               "(n, 3) float64 read-only view of the positions, m (no copy)")
        .def_property_readonly("velocities", [](py::object self) { return state_view(self, true); },
                               "(n, 3) float64 read-only view of the velocities, m/s (no copy)")
        .def("set_positions",
             [](Simulation& s, const py::object& x) {
                 Simulation::Guard guard(s);
                 const auto v = state_input(s, x, "positions");
                 if (!s.get().set_positions(v)) throw Error("set_positions: refused by the runtime");
             },
             py::arg("x"))
        .def("set_velocities",
             [](Simulation& s, const py::object& x) {
                 Simulation::Guard guard(s);
                 const auto v = state_input(s, x, "velocities");
                 if (!s.get().set_velocities(v)) throw Error("set_velocities: refused by the runtime");
             },
             py::arg("v"))
        .def("cut", &cut, py::arg("normal") = py::none(), py::arg("offset") = 0.0, py::arg("box") = py::none(),
             py::arg("triangle") = py::none(),
             "cut(normal, offset=0, box=None) along the plane normal·X = offset, or cut(triangle=(a, b, c)); "
             "rest coordinates; returns a CutReport")
        .def("energy",
             [](Simulation& s) {
                 Simulation::Guard guard(s);
                 return s.get().energy();
             })
        .def("internal_forces",
             [](Simulation& s) {
                 Simulation::Guard guard(s);
                 py::array_t<double> out({static_cast<py::ssize_t>(s.get().node_count()), py::ssize_t{3}});
                 s.get().internal_forces({out.mutable_data(), static_cast<std::size_t>(out.size())});
                 return out;
             },
             "(n, 3) internal elastic forces at the current positions, N (a new array)")
        .def("set_dt",
             [](Simulation& s, double dt) {
                 Simulation::Guard guard(s);
                 const auto r = s.get().set_dt(dt);
                 flush_warnings();
                 if (!r.ok()) throw Error(runtime_message(r.error()));
                 return r.value();
             },
             py::arg("dt"))
        .def_property_readonly("last_step", [](Simulation& s) { Simulation::Guard g(s); return s.get().last_step(); })
        .def_property_readonly("totals", [](Simulation& s) { Simulation::Guard g(s); return s.get().totals(); })
        .def_property_readonly("phases", [](Simulation& s) { return phases_dict(s.get().phases()); })
        .def_property_readonly("dt", [](Simulation& s) { return s.get().dt(); }, "s")
        .def_property_readonly("time", [](Simulation& s) { Simulation::Guard g(s); return s.get().time(); }, "s")
        .def_property_readonly("stability_radius", [](Simulation& s) { return s.get().stability_radius(); })
        .def_property_readonly("node_count", [](Simulation& s) { Simulation::Guard g(s); return s.get().node_count(); })
        .def_property_readonly("tet_count", [](Simulation& s) { Simulation::Guard g(s); return s.get().tet_count(); })
        .def_property_readonly("constraint_count",
                               [](Simulation& s) { Simulation::Guard g(s); return s.get().constraint_count(); })
        .def_property_readonly("fixed_mask",
                               [](Simulation& s) {
                                   Simulation::Guard g(s);
                                   const auto f = s.get().fixed_mask();
                                   py::array_t<bool> out(static_cast<py::ssize_t>(f.size()));
                                   for (std::size_t i = 0; i < f.size(); ++i) out.mutable_data()[i] = f[i] != 0;
                                   return out;
                               },
                               "(n,) bool, a new array")
        .def_property_readonly("cut_reports", [](Simulation& s) {
            Simulation::Guard g(s);
            const auto r = s.get().cut_reports();
            return std::vector<runtime::CutReport>(r.begin(), r.end());
        });
}

}  // namespace stab::python

PYBIND11_MODULE(stab, m) { stab::python::define_module(m); }
