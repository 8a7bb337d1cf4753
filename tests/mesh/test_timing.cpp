// SPDX-License-Identifier: MIT
// Reading and writing a mesh of about 10⁶ tets. Disabled by default (it takes seconds); run with
// test_mesh --gtest_also_run_disabled_tests --gtest_filter='*Timing*'.

#include <chrono>
#include <cstdio>

#include <gtest/gtest.h>

#include "mesh_files.hpp"
#include "stab/mesh/read.hpp"
#include "stab/mesh/write.hpp"

namespace {

using namespace stab;
using namespace stab::test;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
    return std::chrono::duration<double>(Clock::now() - start).count();
}

/// An n × n × n block of cubes, each cut into the six tets of cube_tets().
TetMesh block(int n) {
    TetMesh mesh;
    const int m = n + 1;
    for (int k = 0; k < m; ++k)
        for (int j = 0; j < m; ++j)
            for (int i = 0; i < m; ++i)
                mesh.points.push_back({0.01 * i, 0.01 * j, 0.01 * k});
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                std::int32_t corner[8];
                for (int c = 0; c < 8; ++c)
                    corner[c] = (i + (c & 1)) + m * ((j + ((c >> 1) & 1)) + m * (k + ((c >> 2) & 1)));
                for (const auto& t : cube_tets())
                    mesh.tets.push_back({corner[t[0]], corner[t[1]], corner[t[2]], corner[t[3]]});
            }
    return mesh;
}

TEST(MeshTiming, DISABLED_MillionTets) {
    TempDir dir;
    const TetMesh mesh = block(55);
    const std::size_t nt = mesh.tets.size();
    stab::Model model;
    for (const auto& t : mesh.tets)
        model.tets.insert(model.tets.end(), t.begin(), t.end());
    for (std::size_t e = 0; e < nt; ++e) {
        model.shape_class.push_back(static_cast<std::uint8_t>(e % 7));
        model.omega2.push_back(1e6 + double(e));
        model.filtered_modes.push_back(static_cast<std::uint8_t>(e % 2));
        model.constraint_kind.push_back(static_cast<std::uint8_t>(e % 3));
    }
    mesh::ElementMeasures measures{std::vector<double>(nt, 1e-6 / 6), std::vector<double>(nt, 35.3),
                                   std::vector<double>(nt, 90.0), std::vector<double>(nt, 0.577)};

    auto start = Clock::now();
    mesh::write_classified_vtu(dir / "big.vtu", mesh, model, measures);
    const double write_s = seconds_since(start);
    start = Clock::now();
    const TetMesh back = mesh::read_mesh(dir / "big.vtu");
    const double read_s = seconds_since(start);
    EXPECT_EQ(back.tets, mesh.tets);

    std::string msh = "$MeshFormat\n4.1 0 8\n$EndMeshFormat\n$Nodes\n1 " +
                      std::to_string(mesh.points.size()) + " 1 " + std::to_string(mesh.points.size()) +
                      "\n3 1 0 " + std::to_string(mesh.points.size()) + "\n";
    for (std::size_t i = 0; i < mesh.points.size(); ++i)
        msh += std::to_string(i + 1) + "\n";
    char line[128];
    for (const auto& p : mesh.points) {
        std::snprintf(line, sizeof line, "%.17g %.17g %.17g\n", p[0], p[1], p[2]);
        msh += line;
    }
    msh += "$EndNodes\n$Elements\n1 " + std::to_string(nt) + " 1 " + std::to_string(nt) + "\n3 1 4 " +
           std::to_string(nt) + "\n";
    for (std::size_t e = 0; e < nt; ++e) {
        const auto& t = mesh.tets[e];
        std::snprintf(line, sizeof line, "%zu %d %d %d %d\n", e + 1, t[0] + 1, t[1] + 1, t[2] + 1, t[3] + 1);
        msh += line;
    }
    msh += "$EndElements\n";
    write_text(dir / "big.msh", msh);
    start = Clock::now();
    const TetMesh from_msh = mesh::read_mesh(dir / "big.msh");
    const double msh_s = seconds_since(start);
    EXPECT_EQ(from_msh.tets, mesh.tets);

    std::vector<double> x(3 * mesh.points.size(), 0.5);
    mesh::PvdSeriesWriter series(dir / "series", "big", model.tets, mesh.points.size());
    start = Clock::now();
    for (int f = 0; f < 3; ++f)
        series.write_frame(f, x, x, x, model.shape_class, {});
    const double frame_s = seconds_since(start) / 3;
    series.finish();

    std::printf(
        "%zu tets, %zu points: classified .vtu write %.2f s (%.1f MB), read %.2f s; "
        ".msh 4.1 read %.2f s (%.1f MB); .pvd frame write %.2f s\n",
        nt, mesh.points.size(), write_s, double(std::filesystem::file_size(dir / "big.vtu")) / 1e6, read_s,
        msh_s, double(msh.size()) / 1e6, frame_s);
}

}  // namespace
