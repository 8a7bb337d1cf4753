// SPDX-License-Identifier: MIT
// stab-prep: from a tetrahedral mesh to a classified, filtered, cached model.
//
//   stab-prep mesh.vtu                       # writes mesh.stab and mesh.classified.vtu beside it
//   stab-prep --dt 1e-3 --young-modulus 1e5 --output-dir out mesh.msh
//   stab-prep --scene liver.scene --json
//
// Reads and validates the mesh before any work; nothing is written when the input is bad.

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "../common/prepare.hpp"
#include "../common/scene.hpp"
#include "../common/terminal.hpp"
#include "stab/bake/bake.hpp"
#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#if STAB_WITH_VTK
#include "stab/mesh/write.hpp"
#endif

namespace fs = std::filesystem;
using namespace stab;

namespace {

/// The output folder: checked before any work (it, or the nearest existing folder above it,
/// must be a writable folder), created only once the bake has succeeded.
fs::path output_dir(const tools::Scene& scene, const fs::path& mesh, bool create) {
    fs::path dir = scene.output.dir.empty() ? mesh.parent_path() : scene.output.dir;
    if (dir.empty())
        dir = ".";
    std::error_code ec;
    fs::path probe = dir;
    while (!fs::exists(probe, ec) && probe.has_parent_path() && probe != probe.parent_path())
        probe = probe.parent_path();
    if (!fs::exists(probe, ec))
        probe = ".";
    if (!fs::is_directory(probe, ec))
        throw Exception(probe.string() + ": the output path is not a folder");
    if (::access(probe.c_str(), W_OK) != 0)
        throw Exception(probe.string() + ": the output folder is not writable");
    if (create && !fs::exists(dir, ec)) {
        fs::create_directories(dir, ec);
        if (ec)
            throw Exception(dir.string() + ": cannot create the output folder: " + ec.message());
    }
    return dir;
}

/// The ParaView script that shows the classified mesh (stab_view.py), installed beside the
/// tools as ../share/stab/paraview/ (the build tree has the same layout); relative to the
/// working folder when it lies below it, empty when it is not there.
fs::path view_script() {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (ec)
        return {};
    const fs::path script =
        (exe.parent_path().parent_path() / "share/stab/paraview/stab_view.py").lexically_normal();
    if (!fs::is_regular_file(script, ec))
        return {};
    const fs::path relative = script.lexically_relative(fs::current_path(ec));
    return !ec && !relative.empty() && *relative.begin() != ".." ? relative : script;
}

/// The name outputs are derived from: liver.vtu -> liver; tetgen's mesh.1.ele -> mesh.1.
std::string stem(const fs::path& mesh) { return mesh.stem().string(); }

nlohmann::json summary_json(const bake::Summary& s, const cache::Model& m, const fs::path& cache_path,
                            const fs::path& vtu_path, double seconds) {
    nlohmann::json j;
    j["nodes"] = s.nodes;
    j["tets"] = s.tets;
    j["material"] = {{"young_modulus", m.info.material.young_modulus},
                     {"poisson_ratio", m.info.material.poisson_ratio},
                     {"density", m.info.material.density}};
    j["dt"] = s.dt;
    j["dt_automatic"] = s.dt_automatic;
    j["dt_critical_unfiltered"] = s.dt_critical_unfiltered;
    j["gain"] = s.gain;
    j["stability_radius"] = m.info.stability_radius;
    j["safety"] = m.info.safety;
    j["omega2_limit"] = s.omega2_limit;
    nlohmann::json classes = nlohmann::json::object();
    for (int c = 0; c < shape_class_count; ++c)
        classes[std::string(shape_class_name(static_cast<ShapeClass>(c)))] = {
            {"elements", s.per_class[c]}, {"filtered", s.filtered_per_class[c]}};
    j["classes"] = classes;
    j["filtered_elements"] = s.filtered_elements;
    j["filtered_modes"] = s.filtered_modes;
    j["constraints"] = {{"edge", s.edge_constraints},
                        {"height", s.height_constraints},
                        {"volume", s.volume_constraints},
                        {"modal", s.modal_constraints}};
    j["treatment"] = std::string(treatment_name(s.treatment));
    j["selection"] = std::string(selection_name(s.selection));
    j["candidates"] = s.candidates;
    if (!s.selection_note.empty())
        j["selection_note"] = s.selection_note;
    if (s.selection == FilterSelection::certified)
        j["certified"] = {{"lambda", s.certified_lambda},
                          {"necessary", s.necessary},
                          {"lambda_unfiltered", s.global_lambda_unfiltered},
                          {"omega2_limit", s.omega2_limit},
                          {"lanczos_runs", s.lanczos_runs},
                          {"seconds", s.certify_seconds}};
    if (s.treatment == Treatment::hybrid)
        j["hybrid"] = {{"mass_elements", s.mass_elements},
                       {"implicit_elements", s.filtered_elements},
                       {"added_mass_fraction", s.added_mass_fraction}};
    j["cache"] = cache_path.string();
    j["classified"] = vtu_path.string();
    j["mesh_hash"] = m.info.mesh_hash;
    j["seconds"] = seconds;
    return j;
}

void print_summary(std::ostream& os, const bake::Summary& s, const cache::Model& m, const tools::Scene& scene,
                   const fs::path& cache_path, const fs::path& vtu_path, double seconds) {
    char line[256];
    os << "stab-prep " << STAB_VERSION << ": " << scene.mesh.string() << '\n';
    std::snprintf(line, sizeof line, "  mesh          %zu tets, %zu nodes\n", s.tets, s.nodes);
    os << line;
    std::snprintf(line, sizeof line, "  material      E = %g Pa, nu = %g, rho = %g kg/m^3\n",
                  m.info.material.young_modulus, m.info.material.poisson_ratio, m.info.material.density);
    os << line;
    std::snprintf(line, sizeof line, "  integrator    %s, c = %g (damping %g /s), safety %g\n",
                  tools::integrator_name(scene.bake.integrator).c_str(), m.info.stability_radius,
                  scene.bake.damping, m.info.safety);
    os << line;
    if (s.dt_automatic)
        std::snprintf(
            line, sizeof line,
            "  dt            %.4g s (automatic: at most %g%% of the elements filtered; set --dt to choose)\n",
            s.dt, 100 * scene.bake.auto_step.filtered_fraction);
    else
        std::snprintf(line, sizeof line, "  dt            %.4g s\n", s.dt);
    os << line;
    std::snprintf(line, sizeof line, "  unfiltered    critical dt %.4g s (element bound): gain %.3g x\n",
                  s.dt_critical_unfiltered, s.gain);
    os << line;
    os << "  classes       class          elements  filtered\n";
    for (int c = 0; c < shape_class_count; ++c) {
        std::snprintf(line, sizeof line, "                %-13s %9zu %9zu\n",
                      std::string(shape_class_name(static_cast<ShapeClass>(c))).c_str(), s.per_class[c],
                      s.filtered_per_class[c]);
        os << line;
    }
    std::snprintf(
        line, sizeof line, "  filtered      %zu elements (%.3g%%), %zu modes\n", s.filtered_elements,
        s.tets ? 100.0 * static_cast<double>(s.filtered_elements) / static_cast<double>(s.tets) : 0.0,
        s.filtered_modes);
    os << line;
    std::snprintf(line, sizeof line, "  treatment     %s, selection %s\n",
                  std::string(treatment_name(s.treatment)).c_str(),
                  std::string(selection_name(s.selection)).c_str());
    os << line;
    if (!s.selection_note.empty())
        os << "                not certified: " << s.selection_note << '\n';
    if (s.selection == FilterSelection::certified) {
        std::snprintf(
            line, sizeof line,
            "  certified     %zu of %zu elements above the element bound filtered: Lanczos lambda_max\n"
            "                %.4g 1/s^2 <= limit %.4g (unfiltered %.4g; %d estimates, %.2f s)\n",
            s.filtered_elements, s.candidates, s.certified_lambda, s.omega2_limit, s.global_lambda_unfiltered,
            s.lanczos_runs, s.certify_seconds);
        os << line;
        std::snprintf(line, sizeof line,
                      "                %zu of them must be filtered in any certified model at this dt (each "
                      "one's own share of\n"
                      "                the spectrum, its stiffness over its corners' assembled masses, is "
                      "above the limit)\n",
                      s.necessary);
        os << line;
    }
    if (s.treatment == Treatment::hybrid) {
        std::snprintf(line, sizeof line,
                      "  hybrid        %zu elements with mass at their corners (%.3g %% of the mesh's mass "
                      "added), %zu implicit\n",
                      s.mass_elements, 100 * s.added_mass_fraction, s.filtered_elements);
        os << line;
    }
    if (s.treatment == Treatment::modal_constraints)
        std::snprintf(line, sizeof line, "  constraints   %zu modal\n", s.modal_constraints);
    else
        std::snprintf(line, sizeof line, "  constraints   %zu edge, %zu height, %zu volume\n",
                      s.edge_constraints, s.height_constraints, s.volume_constraints);
    os << line;
    os << "  wrote         " << cache_path.string() << '\n';
    if (!vtu_path.empty())
        os << "                " << vtu_path.string() << '\n';
    if (!vtu_path.empty()) {
        const fs::path script = view_script();
        if (!script.empty())
            os << "  view          pvpython " << script.string() << ' ' << vtu_path.string() << '\n';
    }
    std::snprintf(line, sizeof line, "  time          %.3f s\n", seconds);
    os << line;
}

int run(int argc, char** argv) {
    std::string positional;
    const auto parsed = tools::parse_command_line(tools::Tool::prep, argc, argv, positional);
    if (!parsed)
        return tools::exit_ok;
    tools::Scene scene = *parsed;
    tools::install_stderr_log("stab-prep", scene.output.verbose);
    if (scene.mesh.empty()) {
        std::cerr
            << "stab-prep: no mesh given (stab-prep mesh.vtu, or [mesh] file = ... in a scene; see --help)\n";
        return tools::exit_usage;
    }
    const auto start = std::chrono::steady_clock::now();
    log(LogLevel::debug, "effective options:\n" + tools::describe(scene));

    auto lap = [last = start](const char* what) mutable {
        const auto now = std::chrono::steady_clock::now();
        log(LogLevel::debug, std::string(what) + ": " +
                                 std::to_string(std::chrono::duration<double>(now - last).count()) + " s");
        last = now;
    };
    (void)tools::bake_settings(scene);  // bad options fail before the mesh is read or a folder made
    output_dir(scene, scene.mesh, false);
    tools::ProgressBar bar("baking");
    const tools::Prepared prepared = tools::prepare(scene, bar.sink());
    bar.done();
    const fs::path dir = output_dir(scene, scene.mesh, true);
    lap("read, validate, bake");
    const auto& mesh = prepared.mesh;
    const auto& model = prepared.model;
    const auto& summary = prepared.summary;
    const auto& measures = prepared.measures;

    const fs::path cache_path = dir / (stem(scene.mesh) + ".stab");
    fs::path vtu_path;
#if STAB_WITH_VTK
    vtu_path = dir / (stem(scene.mesh) + ".classified.vtu");
#endif
    // Both outputs are written to temporaries beside them and renamed into place only when both
    // are complete, so that a failure (a folder in the way, a full disk) leaves an earlier run's
    // outputs as they were and creates nothing.
    for (const auto& p : {cache_path, vtu_path}) {
        std::error_code ec;
        if (!p.empty() && fs::is_directory(p, ec))
            throw Exception(p.string() + ": is a folder, cannot write the output there");
    }
    const std::string tag = ".tmp-" + std::to_string(::getpid()) + "-";
    const fs::path cache_tmp = dir / (tag + cache_path.filename().string());
    const fs::path vtu_tmp = vtu_path.empty() ? fs::path() : dir / (tag + vtu_path.filename().string());
    const auto remove_temporaries = [&] {
        std::error_code ec;
        fs::remove(cache_tmp, ec);
        if (!vtu_tmp.empty())
            fs::remove(vtu_tmp, ec);
    };
    try {
#if STAB_WITH_VTK
        mesh::write_classified_vtu(vtu_tmp, mesh, model, measures);
        lap("write classified .vtu");
#else
        log(LogLevel::warning, "built without VTK: no classified .vtu written");
#endif
        cache::write(cache_tmp, model);
        lap("write cache");
        if (!vtu_tmp.empty())
            fs::rename(vtu_tmp, vtu_path);
        fs::rename(cache_tmp, cache_path);
    } catch (const fs::filesystem_error& e) {
        remove_temporaries();
        throw Exception(e.path1().string() + ": cannot write the output: " + e.code().message());
    } catch (...) {
        remove_temporaries();
        throw;
    }
    const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

    if (scene.output.json)
        std::cout << summary_json(summary, model, cache_path, vtu_path, seconds).dump(2) << '\n';
    else if (!scene.output.quiet)
        print_summary(std::cout, summary, model, scene, cache_path, vtu_path, seconds);
    return tools::exit_ok;
}

}  // namespace

int main(int argc, char** argv) { return stab::tools::guarded_main("stab-prep", run, argc, argv); }
