// SPDX-License-Identifier: MIT
#include "prepare.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "stab/bake/validate.hpp"
#include "stab/core/log.hpp"
#include "stab/mesh/read.hpp"
#include "terminal.hpp"

namespace stab::tools {

bake::Settings bake_settings(const Scene& scene) {
    bake::Settings s = scene.bake;
    try {
        bake::check_settings(s);
    } catch (const Exception& e) {
        throw UsageError(e.what());
    }
    return s;
}

Prepared prepare(const Scene& scene, const ProgressSink& progress) {
    auto settings = bake_settings(scene);  // bad options fail before the mesh is read
    settings.progress = progress;
    Prepared p;
    p.mesh = mesh::read_mesh(scene.mesh);
    if (scene.mesh_scale != 1.0)
        for (auto& point : p.mesh.points)
            for (double& c : point)
                c *= scene.mesh_scale;
    const auto report = bake::validate(p.mesh, scene.validate);
    for (const auto& w : report.warnings)
        log(LogLevel::warning, w);
    if (report.reoriented)
        log(LogLevel::warning, std::to_string(report.reoriented) + " inverted tets reoriented");
    std::vector<double> pts(3 * p.mesh.points.size());
    for (std::size_t i = 0; i < p.mesh.points.size(); ++i)
        for (int k = 0; k < 3; ++k)
            pts[3 * i + static_cast<std::size_t>(k)] = p.mesh.points[i][k];
    try {  // a step at which the filter limit over- or underflows is a bad option: refused now
        bake::check_step(p.mesh, settings);
    } catch (const Exception& e) {
        throw UsageError(e.what());
    }
    const double strain = weight_strain(p.mesh, settings.material, scene.runtime.gravity);
    if (strain > 1) {
        char text[160];
        // Three significant digits without an exponent (the percentage is above 100): "1960 %",
        // not "1.96e+03 %".
        const double percent = 100 * strain;
        const double unit = std::pow(10.0, std::floor(std::log10(percent)) - 2);
        std::snprintf(text, sizeof text, "%.0f %%", std::round(percent / unit) * unit);
        log(LogLevel::warning,
            scene.mesh.string() + ": under gravity its own weight strains the body by about " + text +
                " (rho |g| L / E, L its extent along gravity): expect it to be crushed, its elements "
                "to invert and the run to diverge; is the mesh in metres? ([mesh] scale, "
                "--mesh-scale)");
    }
    const auto mask = fixed_mask(scene, pts, p.mesh.fixed);
    if (std::any_of(mask.begin(), mask.end(), [](auto f) { return f != 0; }))
        p.mesh.fixed = mask;
    p.model = bake::bake(p.mesh, settings, &p.summary, &p.measures);
    return p;
}

double weight_strain(const TetMesh& mesh, const Material& material, const Vec3d& gravity) {
    const double g = std::hypot(gravity[0], gravity[1], gravity[2]);
    if (!(g > 0) || mesh.points.empty() || !(material.young_modulus > 0))
        return 0;
    double lo = 1e300, hi = -1e300;
    for (const auto& x : mesh.points) {
        const double along = (x[0] * gravity[0] + x[1] * gravity[1] + x[2] * gravity[2]) / g;
        lo = std::min(lo, along);
        hi = std::max(hi, along);
    }
    return material.density * g * (hi - lo) / material.young_modulus;
}

}  // namespace stab::tools
