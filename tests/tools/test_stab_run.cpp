// stab-run end to end: a scene runs and writes a readable series; a damaged cache and a
// diverging run are reported with exit code 1.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "run_tool.hpp"
#include "stab/config.hpp"

#if STAB_WITH_VTK
#include <vtkDataArray.h>
#include <vtkNew.h>
#include <vtkPointData.h>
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
    const auto r = run_tool(STAB_RUN_EXE, "--json --duration 0.2 --output-dir '" + dir().string() + "' --scene '" + scene.string() + "'");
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
    for (std::size_t p = xml.find("<DataSet"); p != std::string::npos; p = xml.find("<DataSet", p + 1)) ++frames;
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
    for (vtkIdType i = 0; i < d->GetNumberOfTuples(); ++i) lowest = std::min(lowest, d->GetComponent(i, 2));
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

TEST_F(StabRun, ImplicitSolverSettingsAreChecked) {
    const fs::path scene = fs::path(STAB_SOURCE_DIR) / "samples/wedges/wedges.scene";
    const std::string base = "-q --duration 0.01 --output-dir '" + dir().string() + "' --scene '" + scene.string() + "' ";
    for (const char* bad : {"--implicit-cg-tolerance 0", "--implicit-cg-tolerance 1", "--implicit-cg-tolerance nan",
                            "--implicit-cg-iterations 0"}) {
        const auto r = run_tool(STAB_RUN_EXE, base + bad);
        EXPECT_NE(r.status, 0) << bad;
        EXPECT_NE(r.err.find(std::string(bad).find("iterations") != std::string::npos ? "implicit.cg-max-iterations"
                                                                                      : "implicit.cg-tolerance"),
                  std::string::npos)
            << bad << ": " << r.err;
    }
    // A loose tolerance still runs the implicit treatment to the end; its iterations are reported.
    const auto r = run_tool(STAB_RUN_EXE, "--json --duration 0.05 --treatment implicit --implicit-cg-tolerance 1e-6 --output-dir '" +
                                              dir().string() + "' --scene '" + scene.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["status"], "ok");
    EXPECT_GT(j["projection_iterations"].get<int>(), 0);
}
