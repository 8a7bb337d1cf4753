// SPDX-License-Identifier: MIT
// stab-run end to end: a scene runs and writes a readable series; a damaged cache and a
// diverging run are reported with exit code 1, a run that diverged while elements were inverted
// with their count.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "run_tool.hpp"
#include "stab/config.hpp"

#if STAB_WITH_VTK
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkFieldData.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridReader.h>
#endif

namespace fs = std::filesystem;
using stab::test::run_tool;

namespace {

class StabRun : public stab::test::TempDirTest {};

}  // namespace

TEST_F(StabRun, WedgeSceneRunsAndWritesASeries) {
    const fs::path scene = fs::path(STAB_SOURCE_DIR) / "samples/wedges/wedges.scene";
    const auto r = run_tool(STAB_RUN_EXE, "--json --duration 0.2 --output-dir '" + dir().string() +
                                              "' --scene '" + scene.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["status"], "ok");
    EXPECT_DOUBLE_EQ(j["dt"].get<double>(), 7e-4);
    EXPECT_EQ(j["steps"].get<int>(), 286);  // ⌈0.2 / 7e-4⌉
    EXPECT_GT(j["projection_iterations"].get<int>(), 0);
    EXPECT_LT(j["max_violation"].get<double>(), 1e-6);
    // Time per simulated second is the mean step over Δt; the phases are parts of that mean.
    const double mean = j["seconds_per_step_mean"].get<double>();
    EXPECT_DOUBLE_EQ(j["seconds_per_simulated_second"].get<double>(), mean / 7e-4);
    double phases = 0;
    for (const char* p : {"forces", "integrate", "treatment", "health"}) {
        const double t = j["phase_seconds_per_step"][p].get<double>();
        EXPECT_GE(t, 0.0) << p;
        phases += t;
    }
    EXPECT_LE(phases, mean * (1 + 1e-12));
    EXPECT_GT(mean, 0.0);
    const fs::path pvd = j["pvd"].get<std::string>();
    ASSERT_TRUE(fs::exists(pvd));
    std::ifstream in(pvd);
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string xml = ss.str();
    std::size_t frames = 0;
    for (std::size_t p = xml.find("<DataSet"); p != std::string::npos; p = xml.find("<DataSet", p + 1))
        ++frames;
    EXPECT_GE(frames, 10u);  // 60 frames per simulated second over 0.2 s, plus the first
#if STAB_WITH_VTK
    vtkNew<vtkXMLUnstructuredGridReader> reader;
    reader->SetFileName((dir() / "wedge_stack_000001.vtu").c_str());
    reader->Update();
    auto* g = reader->GetOutput();
    EXPECT_EQ(g->GetNumberOfCells(), 30);
    ASSERT_NE(g->GetPointData()->GetArray("displacement"), nullptr);
    ASSERT_NE(g->GetPointData()->GetArray("velocity"), nullptr);
    // Gravity pulls the stack down: some node has moved down.
    auto* d = g->GetPointData()->GetArray("displacement");
    double lowest = 0;
    for (vtkIdType i = 0; i < d->GetNumberOfTuples(); ++i)
        lowest = std::min(lowest, d->GetComponent(i, 2));
    EXPECT_LT(lowest, 0.0);
#endif
}

TEST_F(StabRun, DamagedCacheIsRefused) {
    const fs::path mesh = dir() / "w.msh";
    ASSERT_EQ(run_tool(STAB_MESH_EXE, "wedges '" + mesh.string() + "'").status, 0);
    ASSERT_EQ(run_tool(STAB_PREP_EXE, "-q --dt 7e-4 --density 0.05 '" + mesh.string() + "'").status, 0);
    const fs::path cache = dir() / "w.stab";
    {
        std::fstream f(cache, std::ios::in | std::ios::out | std::ios::binary);
        f.seekp(300);
        f.put('\x5a');
    }
    const auto r = run_tool(STAB_RUN_EXE, "'" + cache.string() + "'");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("w.stab"), std::string::npos) << r.err;
    fs::resize_file(cache, 100);
    EXPECT_EQ(run_tool(STAB_RUN_EXE, "'" + cache.string() + "'").status, 1);
}

TEST_F(StabRun, AStepAboveTheCertificateIsRefused) {
    const fs::path mesh = dir() / "w.msh";
    ASSERT_EQ(run_tool(STAB_MESH_EXE, "wedges '" + mesh.string() + "'").status, 0);
    ASSERT_EQ(run_tool(STAB_PREP_EXE, "-q --dt 3e-5 --density 0.05 '" + mesh.string() + "'").status, 0);
    const auto r = run_tool(STAB_RUN_EXE, "--dt 7e-4 '" + (dir() / "w.stab").string() + "'");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("unstable_step"), std::string::npos) << r.err;
}

// A body crushed by its own weight (the plain cube at E = 500 Pa: ρ|g|L/E ≈ 20) inverts its
// elements, and the corotated model then blows up at a step well inside its element bound: the
// failure names how many elements were inverted at once and what to check. The same cube at its
// own stiffness, at the same fraction of its element bound, inverts none and runs to the end.
TEST_F(StabRun, ARunThatFailsWhileElementsAreInvertedSaysSo) {
    const fs::path scene = fs::path(STAB_SOURCE_DIR) / "samples/cube/cube.scene";
    const std::string common = "--damping 0 --duration 10 --output-every 100000 --output-dir '" +
                               dir().string() + "' --scene '" + scene.string() + "'";
    const auto crushed = run_tool(STAB_RUN_EXE, "--young-modulus 500 --dt 0.03 " + common);
    EXPECT_EQ(crushed.status, 1);
    EXPECT_NE(crushed.err.find("energy_blow_up"), std::string::npos) << crushed.err;
    const std::size_t at = crushed.err.find("before it, ");
    ASSERT_NE(at, std::string::npos) << crushed.err;
    EXPECT_GT(std::stoul(crushed.err.substr(at + 11)), 0u) << crushed.err;
    EXPECT_NE(crushed.err.find("of 1296 elements were inverted at once"), std::string::npos) << crushed.err;
    EXPECT_NE(crushed.err.find("--mesh-scale"), std::string::npos) << crushed.err;

    // 0.03 s is 0.3 of the crushed cube's element-bound step (√(1e5/500) × 6.99 ms); the same
    // fraction at E = 1e5 is 2.12 ms.
    const auto upright = run_tool(STAB_RUN_EXE, "--json --young-modulus 1e5 --dt 2.12e-3 " + common);
    ASSERT_EQ(upright.status, 0) << upright.err;
    const auto j = nlohmann::json::parse(upright.out);
    EXPECT_EQ(j["status"], "ok");
    EXPECT_EQ(j["inverted_elements_max"].get<int>(), 0);
    EXPECT_EQ(upright.err.find("inverted at once"), std::string::npos) << upright.err;
}

TEST_F(StabRun, ImplicitSolverSettingsAreChecked) {
    const fs::path scene = fs::path(STAB_SOURCE_DIR) / "samples/wedges/wedges.scene";
    const std::string base =
        "-q --duration 0.01 --output-dir '" + dir().string() + "' --scene '" + scene.string() + "' ";
    for (const char* bad : {"--implicit-cg-tolerance 0", "--implicit-cg-tolerance 1",
                            "--implicit-cg-tolerance nan", "--implicit-cg-iterations 0"}) {
        const auto r = run_tool(STAB_RUN_EXE, base + bad);
        EXPECT_NE(r.status, 0) << bad;
        EXPECT_NE(
            r.err.find(std::string(bad).find("iterations") != std::string::npos ? "implicit.cg-max-iterations"
                                                                                : "implicit.cg-tolerance"),
            std::string::npos)
            << bad << ": " << r.err;
    }
    // A loose tolerance still runs the implicit treatment to the end; its iterations are reported.
    const auto r =
        run_tool(STAB_RUN_EXE,
                 "--json --duration 0.05 --treatment implicit --implicit-cg-tolerance 1e-6 --output-dir '" +
                     dir().string() + "' --scene '" + scene.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["status"], "ok");
    EXPECT_GT(j["projection_iterations"].get<int>(), 0);
}

namespace {

/// The (time, file) of each frame of a .pvd.
std::vector<std::pair<double, std::string>> pvd_frames(const fs::path& pvd) {
    std::ifstream in(pvd);
    std::stringstream ss;
    ss << in.rdbuf();
    const std::string xml = ss.str();
    std::vector<std::pair<double, std::string>> frames;
    for (auto p = xml.find("<DataSet"); p != std::string::npos; p = xml.find("<DataSet", p + 1)) {
        const auto t = xml.find("timestep=\"", p) + 10, f = xml.find("file=\"", p) + 6;
        frames.emplace_back(std::stod(xml.substr(t, xml.find('"', t) - t)),
                            xml.substr(f, xml.find('"', f) - f));
    }
    return frames;
}

}  // namespace

TEST_F(StabRun, TheLastFrameIsTheFinalStateAtTheEndTime) {
    // 0.0105 s is 15 steps of 0.7 ms: a frame every 4 steps gives 0, 4, 8, 12, and the final 15
    // must follow; every 5 steps ends on a frame of the loop (0, 5, 10, 15), the reference.
    const fs::path scene = fs::path(STAB_SOURCE_DIR) / "samples/wedges/wedges.scene";
    for (const char* every : {"4", "5"}) {
        const auto r =
            run_tool(STAB_RUN_EXE, std::string("-q --threads 1 --duration 0.0105 --output-every ") + every +
                                       " --output-dir '" + (dir() / every).string() + "' --scene '" +
                                       scene.string() + "'");
        ASSERT_EQ(r.status, 0) << r.err;
        EXPECT_EQ(r.err.find('\r'), std::string::npos) << "a progress bar with stderr not a terminal";
    }
    const auto four = pvd_frames(dir() / "4" / "wedge_stack.pvd"),
               five = pvd_frames(dir() / "5" / "wedge_stack.pvd");
    ASSERT_EQ(four.size(), 5u);
    ASSERT_EQ(five.size(), 4u);
    const double expected[] = {0, 4 * 7e-4, 8 * 7e-4, 12 * 7e-4, 15 * 7e-4};
    for (std::size_t f = 0; f < four.size(); ++f)
        EXPECT_DOUBLE_EQ(four[f].first, expected[f]) << f;
    EXPECT_EQ(four.back().first, 0.0105);  // the frame times are step counts times dt, exactly
    EXPECT_EQ(five.back().first, 0.0105);
#if STAB_WITH_VTK
    // The extra frame is the state the run ended in: the same positions as the loop's frame at 15.
    auto read = [](const fs::path& file) {
        vtkNew<vtkXMLUnstructuredGridReader> reader;
        reader->SetFileName(file.c_str());
        reader->Update();
        vtkSmartPointer<vtkUnstructuredGrid> g = reader->GetOutput();
        return g;
    };
    const auto a = read(dir() / "4" / four.back().second), b = read(dir() / "5" / five.back().second);
    const auto before = read(dir() / "4" / four[3].second);
    ASSERT_EQ(a->GetNumberOfPoints(), 22);
    ASSERT_EQ(b->GetNumberOfPoints(), 22);
    double moved = 0;
    for (vtkIdType i = 0; i < 22; ++i)
        for (int k = 0; k < 3; ++k) {
            EXPECT_EQ(a->GetPoint(i)[k], b->GetPoint(i)[k]) << i;
            moved = std::max(moved, std::abs(a->GetPoint(i)[k] - before->GetPoint(i)[k]));
        }
    EXPECT_GT(moved, 0.0);  // and not a copy of the frame at 12 steps
    // Every frame carries the filtered elements and the class names (ParaView's categories).
    vtkDataArray* modes = a->GetCellData()->GetArray("filtered_modes");
    ASSERT_NE(modes, nullptr);
    int filtered = 0;
    for (vtkIdType c = 0; c < modes->GetNumberOfTuples(); ++c)
        filtered += modes->GetTuple1(c) > 0;
    EXPECT_EQ(filtered, 6);
    auto* names = vtkStringArray::SafeDownCast(a->GetFieldData()->GetAbstractArray("shape_class_names"));
    ASSERT_NE(names, nullptr);
    EXPECT_EQ(names->GetValue(3), "wedge");
#endif
}
