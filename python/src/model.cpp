// SPDX-License-Identifier: MIT
// The mesh, model and bake bindings. Why the bake goes through the tools' common code: a bake
// from Python is meant to agree with stab-prep byte for byte, so it takes stab-prep's defaults
// (a default tools scene) and, for a scene file, stab-prep's own parsing and preparation.

#include "model.hpp"

#include <algorithm>
#include <optional>

#include "prepare.hpp"
#include "scene.hpp"
#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/core/log.hpp"
#include "stab/mesh/read.hpp"

namespace stab::python {
namespace {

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
        for (std::size_t k = 0; k < 3; ++k)
            p.mutable_data()[3 * i + k] = m.points[i][k];
    py::array_t<std::int32_t> t({static_cast<py::ssize_t>(m.tets.size()), py::ssize_t{4}});
    for (std::size_t e = 0; e < m.tets.size(); ++e)
        for (std::size_t k = 0; k < 4; ++k)
            t.mutable_data()[4 * e + k] = m.tets[e][k];
    out.points = p;
    out.tets = t;
    if (!m.fixed.empty()) {
        py::array_t<bool> f(static_cast<py::ssize_t>(m.fixed.size()));
        for (std::size_t i = 0; i < m.fixed.size(); ++i)
            f.mutable_data()[i] = m.fixed[i] != 0;
        out.fixed = f;
    } else {
        out.fixed = py::none();
    }
    return out;
}

std::shared_ptr<Model> load_model(const py::object& path) {
    const auto file = path_text(path);
    std::optional<Result<stab::Model>> r;
    {
        py::gil_scoped_release release;
        r.emplace(cache::read(file));
    }
    if (!r->ok())
        throw Exception(r->error().message);
    return std::make_shared<Model>(std::move(*r).value());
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
    d["selection_note"] = s.selection_note;
    d["necessary"] = s.necessary;
    d["certified_lambda"] = s.certified_lambda;
    d["global_lambda_unfiltered"] = s.global_lambda_unfiltered;
    d["lanczos_runs"] = s.lanczos_runs;
    d["mass_elements"] = s.mass_elements;
    d["added_mass_fraction"] = s.added_mass_fraction;
    return d;
}

const char* const bake_options[] = {"dt",
                                    "treatment",
                                    "selection",
                                    "fixed",
                                    "integrator",
                                    "damping",
                                    "safety",
                                    "auto_filtered_fraction",
                                    "certify_margin",
                                    "certify_max_elements",
                                    "hybrid_mass_limit",
                                    "reorient",
                                    "threads"};

std::shared_ptr<Model> bake_arrays(const py::handle& points_obj, const py::handle& tets_obj,
                                   double young_modulus, double poisson_ratio, double density,
                                   const py::kwargs& options) {
    for (const auto& item : options) {
        const auto key = py::str(item.first).cast<std::string>();
        if (std::none_of(std::begin(bake_options), std::end(bake_options),
                         [&](const char* k) { return key == k; })) {
            std::string known;
            for (const char* k : bake_options)
                known += (known.empty() ? "" : ", ") + std::string(k);
            throw Exception("bake: unknown option '" + key +
                            "' (options: young_modulus, poisson_ratio, density, " + known + ")");
        }
    }
    auto given = [&](const char* k) { return options.contains(k) && !options[k].is_none(); };

    // stab-prep's defaults: a default tools::Scene, with what the call gives on top.
    tools::Scene scene = tools::default_scene();
    try {
        scene.bake.material = {young_modulus, poisson_ratio, density};
        if (given("dt"))
            scene.bake.dt = setting<double>(options, "bake", "dt");
        if (given("treatment"))
            tools::set_treatment(
                scene, parse_enum("bake: treatment", setting<std::string>(options, "bake", "treatment"),
                                  treatment_name, treatment_count));
        if (given("selection"))
            scene.bake.selection =
                parse_enum("bake: selection", setting<std::string>(options, "bake", "selection"),
                           selection_name, selection_count);
        if (given("integrator"))
            scene.bake.integrator = parse_enum(
                "bake: integrator", setting<std::string>(options, "bake", "integrator"), integrator_text, 3);
        if (given("damping"))
            scene.bake.damping = setting<double>(options, "bake", "damping");
        if (given("safety"))
            scene.bake.safety = setting<double>(options, "bake", "safety");
        if (given("auto_filtered_fraction"))
            scene.bake.auto_step.filtered_fraction =
                setting<double>(options, "bake", "auto_filtered_fraction");
        if (given("certify_margin"))
            scene.bake.certify_margin = setting<double>(options, "bake", "certify_margin");
        if (given("certify_max_elements")) {
            const int n = setting<int>(options, "bake", "certify_max_elements");
            if (n < 0)
                throw Exception("bake: certify_max_elements = " + std::to_string(n) +
                                ", expected >= 0 (0: any size)");
            scene.bake.certify_max_elements = static_cast<std::size_t>(n);
        }
        if (given("hybrid_mass_limit"))
            scene.bake.hybrid_mass_limit = setting<double>(options, "bake", "hybrid_mass_limit");
        if (given("reorient"))
            scene.validate.reorient = setting<bool>(options, "bake", "reorient");
        if (given("threads"))
            scene.bake.threads = setting<int>(options, "bake", "threads");
    } catch (const py::cast_error& e) {
        throw Exception(std::string("bake: an option has the wrong type: ") + e.what());
    }
    if (given("dt") && !(scene.bake.dt > 0))
        throw Exception("bake: dt = " + std::to_string(scene.bake.dt) +
                        " s, expected > 0 (or None to choose one)");
    const auto settings = tools::bake_settings(scene);

    TetMesh mesh;
    mesh.source = "<numpy>";
    const auto pts = vec3_rows(points_obj, "points");
    mesh.points.resize(pts.size() / 3);
    for (std::size_t i = 0; i < mesh.points.size(); ++i)
        mesh.points[i] = {pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]};
    mesh.tets = tet_rows(tets_obj, mesh.points.size());
    std::vector<std::uint8_t> mask;
    if (given("fixed"))
        mask = node_mask(options["fixed"], mesh.points.size());

    bake::Summary summary;
    ElementMeasures measures;
    stab::Model model;
    {
        py::gil_scoped_release release;
        const auto report = bake::validate(mesh, scene.validate);
        for (const auto& w : report.warnings)
            log(LogLevel::warning, w);
        if (report.reoriented)
            log(LogLevel::warning, std::to_string(report.reoriented) + " inverted tets reoriented");
        // as stab-prep: a mask that fixes nothing bakes no mask
        if (std::any_of(mask.begin(), mask.end(), [](auto f) { return f != 0; }))
            mesh.fixed = mask;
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
    if (!scene)
        throw Exception(file + ": not a scene");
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

void define_mesh(py::module_& m) {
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
}

using ModelClass = py::class_<Model, std::shared_ptr<Model>>;

// The model's arrays, as read-only views that keep the model alive.
void define_model_arrays(ModelClass& model_class) {
    auto arr = [&](const char* name, auto member, py::ssize_t columns, const char* doc) {
        model_class.def_property_readonly(
            name,
            [member, columns](py::object self) {
                auto& me = self.cast<Model&>();
                return view_rows(member(me), columns, self);
            },
            doc);
    };
    arr(
        "rest_positions", [](Model & me) -> auto& { return me.model.rest_positions; }, 3,
        "(n, 3) float64, m");
    arr(
        "tets", [](Model & me) -> auto& { return me.model.tets; }, 4, "(m, 4) int32");
    arr(
        "node_mass", [](Model & me) -> auto& { return me.model.node_mass; }, 1, "(n,) float64, kg");
    arr(
        "shape_class", [](Model & me) -> auto& { return me.model.shape_class; }, 1,
        "(m,) uint8 shape-class codes (stab.shape_class_names)");
    arr(
        "omega2_max", [](Model & me) -> auto& { return me.model.omega2; }, 1,
        "(m,) float64, 1/s²: λmax(Ke)/me of the unfiltered element");
    arr(
        "dt_crit", [](Model & me) -> auto& { return me.dt_crit; }, 1, "(m,) float64, s: c/√omega2_max");
    arr(
        "filtered_modes", [](Model & me) -> auto& { return me.model.filtered_modes; }, 1,
        "(m,) uint8 clamped modes");
    arr(
        "constraint_kind", [](Model & me) -> auto& { return me.model.constraint_kind; }, 1,
        "(m,) uint8 constraint-kind codes (stab.constraint_kind_names)");
    arr(
        "filtered", [](Model & me) -> auto& { return me.model.filtered; }, 1,
        "(k,) int32 filtered element indices");
    arr(
        "edge_nodes", [](Model & me) -> auto& { return me.model.edge_nodes; }, 2, "(e, 2) int32");
    arr(
        "edge_rest", [](Model & me) -> auto& { return me.model.edge_rest; }, 1, "(e,) float64, l0², m²");
    arr(
        "height_nodes", [](Model & me) -> auto& { return me.model.height_nodes; }, 4, "(h, 4) int32");
    arr(
        "height_rest", [](Model & me) -> auto& { return me.model.height_rest; }, 1, "(h,) float64, h0², m²");
    arr(
        "volume_nodes", [](Model & me) -> auto& { return me.model.volume_nodes; }, 4, "(v, 4) int32");
    arr(
        "volume_rest", [](Model & me) -> auto& { return me.model.volume_rest; }, 1, "(v,) float64, 6 V0, m³");
    arr(
        "modal_element", [](Model & me) -> auto& { return me.model.modal_element; }, 1, "(q,) int32");
    arr(
        "modal_vectors", [](Model & me) -> auto& { return me.model.modal_vectors; }, 12, "(q, 12) float64");
    arr(
        "fixed", [](Model & me) -> auto& { return me.model.fixed; }, 1,
        "(n,) uint8 baked fixed mask, or empty");
    arr(
        "added_mass", [](Model & me) -> auto& { return me.model.added_mass; }, 1,
        "(n,) float64, kg: the part of node_mass the hybrid treatment added, or empty");
    arr(
        "volume", [](Model & me) -> auto& { return me.measures.volume; }, 1,
        "(m,) float64, m³ (baked here; else empty)");
    arr(
        "min_dihedral_deg", [](Model & me) -> auto& { return me.measures.min_dihedral_deg; }, 1,
        "(m,) (baked here)");
    arr(
        "max_dihedral_deg", [](Model & me) -> auto& { return me.measures.max_dihedral_deg; }, 1,
        "(m,) (baked here)");
    arr(
        "edge_ratio", [](Model & me) -> auto& { return me.measures.edge_ratio; }, 1, "(m,) (baked here)");
}

// The bake's settings and identity.
void define_model_info(ModelClass& model_class) {
    model_class
        .def_property_readonly(
            "filtered_stiffness",
            [](py::object self) {
                auto& me = self.cast<Model&>();
                const auto k = static_cast<py::ssize_t>(me.model.filtered_stiffness.size() / 144);
                return view(me.model.filtered_stiffness.data(), {k, 12, 12}, self);
            },
            "(k, 12, 12) float64, K'e in the rest frame, N/m")
        .def_property_readonly("node_count", [](const Model& me) { return me.model.node_count(); })
        .def_property_readonly("tet_count", [](const Model& me) { return me.model.tet_count(); })
        .def_property_readonly(
            "dt", [](const Model& me) { return me.model.info.dt; }, "s, the step it was filtered for")
        .def_property_readonly("young_modulus",
                               [](const Model& me) { return me.model.info.material.young_modulus; })
        .def_property_readonly("poisson_ratio",
                               [](const Model& me) { return me.model.info.material.poisson_ratio; })
        .def_property_readonly("density", [](const Model& me) { return me.model.info.material.density; })
        .def_property_readonly("stability_radius",
                               [](const Model& me) { return me.model.info.stability_radius; })
        .def_property_readonly("safety", [](const Model& me) { return me.model.info.safety; })
        .def_property_readonly(
            "omega2_limit", [](const Model& me) { return me.model.info.omega2_limit; }, "1/s²")
        .def_property_readonly(
            "typical_edge", [](const Model& me) { return me.model.info.typical_edge; }, "m")
        .def_property_readonly(
            "treatment", [](const Model& me) { return std::string(treatment_name(me.model.info.treatment)); })
        .def_property_readonly(
            "selection", [](const Model& me) { return std::string(selection_name(me.model.info.selection)); })
        .def_property_readonly("certified_lambda",
                               [](const Model& me) { return me.model.info.certified_lambda; })
        .def_property_readonly("mesh_hash", [](const Model& me) { return me.model.info.mesh_hash; })
        .def_property_readonly("settings_hash", [](const Model& me) { return me.model.info.settings_hash; });
}

// The summary, saving and the repr.
void define_model_io(ModelClass& model_class) {
    model_class
        .def_property_readonly(
            "summary",
            [](const Model& me) -> py::object {
                if (!me.summary)
                    return py::none();
                return summary_dict(*me.summary);
            },
            "what the bake found (as stab-prep's summary), or None for a loaded cache")
        .def(
            "save",
            [](const Model& me, const py::object& path) {
                const auto file = path_text(path);
                py::gil_scoped_release release;
                cache::write(file, me.model);
            },
            py::arg("path"), "Write the .stab cache (atomically)")
        .def(
            "to_bytes",
            [](const Model& me) {
                const auto bytes = cache::serialize(me.model);
                return py::bytes(reinterpret_cast<const char*>(bytes.data()), bytes.size());
            },
            "The bytes save() writes")
        .def("__repr__", [](const Model& me) {
            return "<stab.Model " + std::to_string(me.model.tet_count()) + " tets, " +
                   std::to_string(me.model.node_count()) + " nodes, dt " + std::to_string(me.model.info.dt) +
                   " s, " + std::to_string(me.model.filtered.size()) + " filtered, " +
                   std::string(treatment_name(me.model.info.treatment)) + ">";
        });
}

void define_model_class(py::module_& m) {
    ModelClass model_class(m, "Model", "A baked model (what a .stab cache holds)");
    define_model_arrays(model_class);
    define_model_info(model_class);
    define_model_io(model_class);
}

}  // namespace

void define_model(py::module_& m) {
    define_mesh(m);
    define_model_class(m);
    py::list class_names, kind_names;
    for (int c = 0; c < shape_class_count; ++c)
        class_names.append(std::string(shape_class_name(static_cast<ShapeClass>(c))));
    for (int c = 0; c < constraint_kind_count; ++c)
        kind_names.append(std::string(constraint_kind_name(static_cast<ConstraintKind>(c))));
    m.attr("shape_class_names") = py::tuple(class_names);
    m.attr("constraint_kind_names") = py::tuple(kind_names);

    m.def("load_model", &load_model, py::arg("path"), "Load a .stab cache");
    m.def(
        "bake",
        [](const py::object& points, const py::object& tets, double young_modulus, double poisson_ratio,
           double density, const py::kwargs& options) {
            return bake_arrays(points, tets, young_modulus, poisson_ratio, density, options);
        },
        py::arg("points"), py::arg("tets"), py::kw_only(), py::arg("young_modulus"), py::arg("poisson_ratio"),
        py::arg("density"),
        "bake(points, tets, *, young_modulus, poisson_ratio, density, dt=None, treatment=..., selection=..., "
        "fixed=None, integrator=..., damping=..., safety=..., auto_filtered_fraction=..., "
        "certify_margin=..., certify_max_elements=..., hybrid_mass_limit=..., "
        "reorient=False, threads=...)\n\nValidate and bake a mesh from numpy arrays, as stab-prep does; the "
        "options left out take stab-prep's defaults (docs/stab-prep.md).");
    m.def("bake_scene", &bake_scene, py::arg("path"),
          "Bake a scene file's mesh exactly as stab-prep --scene does");
}

}  // namespace stab::python
