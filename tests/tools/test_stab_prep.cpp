// SPDX-License-Identifier: MIT
// stab-prep end to end: the outputs and the summary on real meshes, exit codes, and that bad
// input never creates or changes an output file.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "run_tool.hpp"
#include "shared_data.hpp"
#include "stab/bake/generate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/config.hpp"
#include "stab/core/types.hpp"

#if STAB_WITH_VTK
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkFieldData.h>
#include <vtkNew.h>
#include <vtkStringArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLUnstructuredGridReader.h>
#endif

namespace fs = std::filesystem;

namespace {

stab::test::ToolRun run(const std::string& args, const std::string& exe = STAB_PREP_EXE) {
    return stab::test::run_tool(exe, args);
}

class StabPrep : public stab::test::TempDirTest {
protected:
    void SetUp() override {
        TempDirTest::SetUp();
        m_dir = dir();
    }
    fs::path m_dir;

    fs::path write_file(const std::string& name, const std::string& text) {
        const fs::path p = m_dir / name;
        std::ofstream(p) << text;
        return p;
    }
    std::vector<fs::path> files() const {
        std::vector<fs::path> v;
        for (const auto& e : fs::recursive_directory_iterator(m_dir))
            v.push_back(e.path().filename());
        std::sort(v.begin(), v.end());
        return v;
    }
};

std::string slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

const char* tet_msh_header =
    "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0 0 1\n$EndNodes\n";

}  // namespace

TEST_F(StabPrep, LiverFromSharedData) {
    STAB_REQUIRE_SHARED_DATA("liver_sofa.vtu");
    const auto r = run("--json --output-dir '" + m_dir.string() + "' '" +
                       stab::test::shared_data("liver_sofa.vtu").string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_GT(j["tets"].get<int>(), 0);
    std::size_t sum = 0, filtered = 0;
    for (const auto& [name, c] : j["classes"].items()) {
        sum += c["elements"].get<std::size_t>();
        filtered += c["filtered"].get<std::size_t>();
    }
    EXPECT_EQ(sum, j["tets"].get<std::size_t>());
    EXPECT_EQ(filtered, j["filtered_elements"].get<std::size_t>());
    EXPECT_TRUE(j["dt_automatic"].get<bool>());
    EXPECT_LE(static_cast<double>(filtered), 0.01 * static_cast<double>(sum));
    EXPECT_NEAR(j["gain"].get<double>(), j["dt"].get<double>() / j["dt_critical_unfiltered"].get<double>(),
                1e-9);

    const fs::path cache = m_dir / "liver_sofa.stab";
    const auto loaded = stab::cache::read(cache);
    ASSERT_TRUE(loaded.ok()) << loaded.error().message;
    EXPECT_EQ(loaded.value().tet_count(), j["tets"].get<std::size_t>());
    EXPECT_EQ(loaded.value().filtered.size(), filtered);
    EXPECT_DOUBLE_EQ(loaded.value().info.dt, j["dt"].get<double>());
#if STAB_WITH_VTK
    vtkNew<vtkXMLUnstructuredGridReader> reader;
    reader->SetFileName((m_dir / "liver_sofa.classified.vtu").c_str());
    reader->Update();
    vtkUnstructuredGrid* g = reader->GetOutput();
    ASSERT_EQ(static_cast<std::size_t>(g->GetNumberOfCells()), loaded.value().tet_count());
    for (const char* name : {"shape_class", "omega2_max", "dt_crit", "filtered_modes", "constraint_kind",
                             "volume", "min_dihedral_deg", "max_dihedral_deg", "edge_ratio"}) {
        vtkDataArray* a = g->GetCellData()->GetArray(name);
        ASSERT_NE(a, nullptr) << name;
        EXPECT_EQ(a->GetNumberOfTuples(), g->GetNumberOfCells()) << name;
        EXPECT_EQ(a->GetNumberOfComponents(), 1) << name;
    }
    auto* names = vtkStringArray::SafeDownCast(g->GetFieldData()->GetAbstractArray("shape_class_names"));
    ASSERT_NE(names, nullptr);
    EXPECT_EQ(names->GetNumberOfValues(), stab::shape_class_count);
    // The arrays agree with the cache.
    vtkDataArray* omega2 = g->GetCellData()->GetArray("omega2_max");
    vtkDataArray* modes = g->GetCellData()->GetArray("filtered_modes");
    for (vtkIdType c = 0; c < g->GetNumberOfCells(); ++c) {
        EXPECT_DOUBLE_EQ(omega2->GetTuple1(c), loaded.value().omega2[static_cast<std::size_t>(c)]);
        EXPECT_EQ(modes->GetTuple1(c), loaded.value().filtered_modes[static_cast<std::size_t>(c)]);
    }
#endif
}

TEST_F(StabPrep, TextSummaryNamesTheStepAndTheGain) {
    const fs::path mesh = m_dir / "wedges.msh";
    ASSERT_EQ(run("wedges '" + mesh.string() + "'", STAB_MESH_EXE).status, 0);
    const auto r = run("--dt 7e-4 --density 0.05 '" + mesh.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    EXPECT_NE(r.out.find("30 tets, 22 nodes"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("dt            0.0007 s"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("gain"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("wedge"), std::string::npos) << r.out;
    EXPECT_TRUE(fs::exists(m_dir / "wedges.stab"));
    // Not a terminal: no progress bar on stderr.
    EXPECT_EQ(r.err.find('\r'), std::string::npos);
}

// The default selection is certified; above certify-max-elements the summary says the element
// bound selected and why, in the text and in the JSON; the paper's treatment brings its selection.
TEST_F(StabPrep, TheSummarySaysWhichSelectionTheModelHasAndWhy) {
    const fs::path mesh = m_dir / "wedges.msh";
    ASSERT_EQ(run("wedges '" + mesh.string() + "'", STAB_MESH_EXE).status, 0);
    const std::string common = "--dt 7e-4 --density 0.05 --output-dir '" + m_dir.string() + "' ";
    const auto plain = run(common + "'" + mesh.string() + "'");
    ASSERT_EQ(plain.status, 0) << plain.err;
    EXPECT_NE(plain.out.find("selection certified"), std::string::npos) << plain.out;
    EXPECT_EQ(plain.out.find("not certified"), std::string::npos) << plain.out;
    const auto over = run(common + "--certify-max-elements 29 '" + mesh.string() + "'");
    ASSERT_EQ(over.status, 0) << over.err;
    EXPECT_NE(over.out.find("selection element-bound"), std::string::npos) << over.out;
    EXPECT_NE(over.out.find("not certified: the mesh's 30 elements are above certify-max-elements (29)"),
              std::string::npos)
        << over.out;
    const auto json = run(common + "--json --certify-max-elements 29 '" + mesh.string() + "'");
    ASSERT_EQ(json.status, 0) << json.err;
    const auto j = nlohmann::json::parse(json.out);
    EXPECT_EQ(j["selection"], "element-bound");
    EXPECT_NE(j["selection_note"].get<std::string>().find("certify-max-elements (29)"), std::string::npos);
    const auto paper = run(common + "--treatment class-constraints '" + mesh.string() + "'");
    ASSERT_EQ(paper.status, 0) << paper.err;
    EXPECT_NE(paper.out.find("treatment     class-constraints, selection element-bound"), std::string::npos)
        << paper.out;
}

// [mesh] scale is a unit: a cube read at twice its size has twice the critical step (ω ∝ 1/L at
// a fixed material). A body whose own weight would strain it beyond 100 % (ρ|g|L/E) is warned
// of, naming the file and the key; the same body at a size it can carry is not.
TEST_F(StabPrep, MeshScaleIsAUnitAndABodyItsWeightWouldCrushIsWarnedOf) {
    const fs::path mesh = m_dir / "cube.msh";  // 1 m: ρ|g|L/E = 1000 · 9.81 · 1 / 1e4 = 98 %
    ASSERT_EQ(run("cube '" + mesh.string() + "' --n 3", STAB_MESH_EXE).status, 0);
    const std::string common =
        "--json --gravity 0 0 -9.81 --output-dir '" + m_dir.string() + "' '" + mesh.string() + "'";
    const auto plain = run(common);
    ASSERT_EQ(plain.status, 0) << plain.err;
    EXPECT_EQ(plain.err.find("crushed"), std::string::npos) << plain.err;
    const auto twice = run(common + " --mesh-scale 2");
    ASSERT_EQ(twice.status, 0) << twice.err;
    const auto a = nlohmann::json::parse(plain.out), b = nlohmann::json::parse(twice.out);
    EXPECT_NEAR(b["dt_critical_unfiltered"].get<double>(), 2 * a["dt_critical_unfiltered"].get<double>(),
                1e-12 * a["dt_critical_unfiltered"].get<double>());
    EXPECT_NE(twice.err.find("cube.msh: under gravity its own weight strains the body by about 196 %"),
              std::string::npos)
        << twice.err;
    EXPECT_NE(twice.err.find("--mesh-scale"), std::string::npos) << twice.err;
    const auto weightless =
        run("--json --output-dir '" + m_dir.string() + "' '" + mesh.string() + "' --mesh-scale 2");
    ASSERT_EQ(weightless.status, 0) << weightless.err;
    EXPECT_EQ(weightless.err.find("crushed"), std::string::npos) << weightless.err;
    for (const char* bad : {"0", "-1", "x"}) {
        const auto r = run("--mesh-scale " + std::string(bad) + " '" + mesh.string() + "'");
        EXPECT_EQ(r.status, 2) << bad;
        EXPECT_NE(r.err.find("--mesh-scale (mesh.scale) = '" + std::string(bad) + "'"), std::string::npos)
            << r.err;
    }
}

TEST_F(StabPrep, CacheIsByteIdenticalForOneAndTwoThreads) {
    const fs::path mesh = m_dir / "cube.msh";
    ASSERT_EQ(run("cube '" + mesh.string() + "' --n 14", STAB_MESH_EXE).status, 0);
    fs::create_directories(m_dir / "a");
    fs::create_directories(m_dir / "b");
    ASSERT_EQ(
        run("-q --threads 1 --dt 1e-2 --output-dir '" + (m_dir / "a").string() + "' '" + mesh.string() + "'")
            .status,
        0);
    ASSERT_EQ(
        run("-q --threads 2 --dt 1e-2 --output-dir '" + (m_dir / "b").string() + "' '" + mesh.string() + "'")
            .status,
        0);
    const auto a = slurp(m_dir / "a" / "cube.stab"), b = slurp(m_dir / "b" / "cube.stab");
    EXPECT_FALSE(a.empty());
    EXPECT_TRUE(a == b);
}

TEST_F(StabPrep, BadInputWritesNothingAndKeepsExistingOutputs) {
    // An existing output pair from an earlier run must survive a failing run.
    const std::string old_cache = "an earlier cache", old_vtu = "an earlier classified file";
    write_file("bad.stab", old_cache);
    write_file("bad.classified.vtu", old_vtu);
    struct Case {
        std::string name, text, expect;
    };
    const std::vector<Case> cases = {
        {"bad.msh", std::string(tet_msh_header) + "$Elements\n1\n1 4 0 1 3 2 4\n$EndElements\n", "inverted"},
        {"bad.msh", std::string(tet_msh_header) + "$Elements\n1\n1 4 0 1 2 3 9\n$EndElements\n", "bad.msh"},
        {"bad.msh", std::string(tet_msh_header) + "$Elements\n1\n1 4 0 1 2 2 4\n$EndElements\n", "repeat"},
        {"bad.msh",
         "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 0.3 0.3 "
         "0\n$EndNodes\n"
         "$Elements\n1\n1 4 0 1 2 3 4\n$EndElements\n",
         "flat"},
        {"bad.msh",
         "$MeshFormat\n2.2 0 8\n$EndMeshFormat\n$Nodes\n4\n1 0 0 0\n2 1 0 0\n3 0 1 0\n4 nan 0 1\n$EndNodes\n"
         "$Elements\n1\n1 4 0 1 2 3 4\n$EndElements\n",
         "bad.msh"},
        {"bad.msh", std::string(tet_msh_header).substr(0, 60), "bad.msh"},
        {"bad.msh",
         "\x7f"
         "ELF garbage \x01\x02\x03",
         "bad.msh"},
        {"bad.vtu", "<VTKFile type=\"UnstructuredGrid\"", "bad.vtu"},
    };
    for (const auto& c : cases) {
        const fs::path in = write_file(c.name, c.text);
        const auto r = run("'" + in.string() + "'");
        EXPECT_EQ(r.status, 1) << c.expect << "\n" << r.err;
        EXPECT_NE(r.err.find(c.expect), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(in.filename().string()), std::string::npos) << r.err;
        EXPECT_EQ(slurp(m_dir / "bad.stab"), old_cache);
        EXPECT_EQ(slurp(m_dir / "bad.classified.vtu"), old_vtu);
        fs::remove(in);
    }
    for (const auto& f : files()) {
        const auto s = f.string();
        EXPECT_TRUE(s == "bad.stab" || s == "bad.classified.vtu") << "unexpected file " << s;
    }
}

TEST_F(StabPrep, MissingFileAndDirectoryAsInput) {
    auto r = run("'" + (m_dir / "nope.vtu").string() + "'");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("nope.vtu"), std::string::npos) << r.err;
    r = run("'" + m_dir.string() + "'");
    EXPECT_EQ(r.status, 1);
    EXPECT_TRUE(files().empty());
}

TEST_F(StabPrep, OutputDirectoryThatIsAFile) {
    const fs::path mesh = m_dir / "w.msh";
    ASSERT_EQ(run("wedges '" + mesh.string() + "'", STAB_MESH_EXE).status, 0);
    write_file("not_a_dir", "x");
    const auto r = run("--output-dir '" + (m_dir / "not_a_dir").string() + "' '" + mesh.string() + "'");
    EXPECT_EQ(r.status, 1);
    EXPECT_NE(r.err.find("not a folder"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(m_dir / "w.stab"));
}

TEST_F(StabPrep, UsageErrorsExitWithTwo) {
    EXPECT_EQ(run("").status, 2);
    auto r = run("--no-such-option x.vtu");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("no-such-option"), std::string::npos) << r.err;
    r = run("--poisson-ratio 0.7 x.vtu");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("poisson-ratio"), std::string::npos) << r.err;
    r = run("--dt abc x.vtu");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("dt"), std::string::npos) << r.err;
    EXPECT_EQ(run("--help").status, 0);
    EXPECT_NE(run("--version").out.find(STAB_VERSION), std::string::npos);
}

TEST_F(StabPrep, SceneFileAndCommandLineOverride) {
    const fs::path mesh = m_dir / "w.msh";
    ASSERT_EQ(run("wedges '" + mesh.string() + "'", STAB_MESH_EXE).status, 0);
    const fs::path scene = write_file(
        "w.scene",
        "[mesh]\nfile = w.msh\n[material]\ndensity = 0.05\nyoung-modulus = 1e4\n[time]\ndt = 1e-3\n");
    auto r = run("--json --scene '" + scene.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    auto j = nlohmann::json::parse(r.out);
    EXPECT_DOUBLE_EQ(j["dt"].get<double>(), 1e-3);
    EXPECT_DOUBLE_EQ(j["material"]["density"].get<double>(), 0.05);
    r = run("--json --dt 2e-3 --scene '" + scene.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    j = nlohmann::json::parse(r.out);
    EXPECT_DOUBLE_EQ(j["dt"].get<double>(), 2e-3);
    // A bad key in the file names the file.
    const fs::path bad = write_file("bad.scene", "[material]\nyoungs = 3\n");
    r = run("--scene '" + bad.string() + "'");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("bad.scene"), std::string::npos) << r.err;
}

TEST_F(StabPrep, VectorOptionsTakeSeveralTokensOrOneQuotedString) {
    const fs::path mesh = m_dir / "w.msh";
    ASSERT_EQ(run("wedges '" + mesh.string() + "'", STAB_MESH_EXE).status, 0);
    fs::create_directories(m_dir / "tokens");
    fs::create_directories(m_dir / "quoted");
    fs::create_directories(m_dir / "free");
    const std::string base = "-v --dt 7e-4 --density 0.05 ";
    // Negative numbers are values, not options; the mesh after the numbers is the positional.
    auto tokens = run(base + "--output-dir '" + (m_dir / "tokens").string() +
                      "' --fixed-box -1 -1 -1 0.1 0.1 0.1 --gravity 0 0 -9.81 --fixed-nodes 10 11 '" +
                      mesh.string() + "'");
    ASSERT_EQ(tokens.status, 0) << tokens.err;
    auto quoted = run(base + "--output-dir '" + (m_dir / "quoted").string() +
                      "' --fixed-box '-1 -1 -1 0.1 0.1 0.1' --gravity='0 0 -9.81' --fixed-nodes '10 11' '" +
                      mesh.string() + "'");
    ASSERT_EQ(quoted.status, 0) << quoted.err;
    for (const auto* r : {&tokens, &quoted})
        EXPECT_NE(r->err.find("loads.gravity = 0 0 -9.81"), std::string::npos)
            << r->err;  // -v: the effective options
    // The fixed nodes are baked: the same cache both ways, another one without them.
    ASSERT_EQ(run("-q --dt 7e-4 --density 0.05 --output-dir '" + (m_dir / "free").string() + "' '" +
                  mesh.string() + "'")
                  .status,
              0);
    const auto a = slurp(m_dir / "tokens" / "w.stab"), b = slurp(m_dir / "quoted" / "w.stab"),
               c = slurp(m_dir / "free" / "w.stab");
    EXPECT_FALSE(a.empty());
    EXPECT_TRUE(a == b);
    EXPECT_FALSE(a == c);
    const auto loaded = stab::cache::read(m_dir / "tokens" / "w.stab");
    ASSERT_TRUE(loaded.ok()) << loaded.error().message;
    // Fixed: the nodes inside the box and nodes 10 and 11.
    const auto& fixed = loaded.value().fixed;
    const auto w = stab::bake::wedge_stack();
    ASSERT_EQ(fixed.size(), w.points.size());
    std::size_t count = 0;
    for (std::size_t i = 0; i < w.points.size(); ++i) {
        const auto& x = w.points[i];
        const bool in_box =
            x[0] >= -1 && x[1] >= -1 && x[2] >= -1 && x[0] <= 0.1 && x[1] <= 0.1 && x[2] <= 0.1;
        EXPECT_EQ(fixed[i], (in_box || i == 10 || i == 11) ? 1 : 0) << i;
        count += fixed[i];
    }
    EXPECT_GT(count, 2u);
    EXPECT_LT(count, w.points.size());

    // A wrong count names the option as given and the count it expects.
    struct Bad {
        std::string args, option, count;
    };
    for (const Bad& bad :
         std::vector<Bad>{{"--gravity 0 0", "--gravity", "expected 3 finite numbers, got 2"},
                          {"--gravity '0 0 -9.81 1'", "--gravity", "expected 3 finite numbers, got 4"},
                          {"--fixed-box -1 -1 -1 0.1 0.1", "--fixed-box", "expected 6 finite numbers, got 5"},
                          {"--initial-velocity 1 nan 2", "--initial-velocity",
                           "expected 3 finite numbers: 'nan' is not one"}}) {
        const auto r = run(bad.args + " '" + mesh.string() + "'");
        EXPECT_EQ(r.status, 2) << bad.args << '\n' << r.err;
        EXPECT_NE(r.err.find(bad.option), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(bad.count), std::string::npos) << r.err;
    }
}

TEST_F(StabPrep, AStepWhoseFilterLimitOverflowsIsRefusedBeforeTheBake) {
    const fs::path mesh = m_dir / "w.msh";
    ASSERT_EQ(run("wedges '" + mesh.string() + "'", STAB_MESH_EXE).status, 0);
    // The range that works, from the corner masses ρV/4 of the same mesh: ω²limit·me within the
    // normal doubles, ω²limit = (0.9 · 2 / dt)² (symplectic Euler, undamped).
    const auto w = stab::bake::wedge_stack();
    double lo = 1e300, hi = 0;
    for (const auto& t : w.tets) {
        const auto& a = w.points[t[0]];
        double e[3][3];
        for (int k = 0; k < 3; ++k)
            for (int d = 0; d < 3; ++d)
                e[k][d] = w.points[t[k + 1]][d] - a[d];
        const double v = std::abs(e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                                  e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                                  e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0])) /
                         6;
        lo = std::min(lo, 0.05 * v / 4);
        hi = std::max(hi, 0.05 * v / 4);
    }
    ASSERT_LT(hi, 1.0);
    const double dt_min = 1.8 / std::sqrt(std::numeric_limits<double>::max());
    const double dt_max = 1.8 * std::sqrt(lo) / std::sqrt(std::numeric_limits<double>::min());
    const std::string base = "--density 0.05 --output-dir '" + (m_dir / "out").string() + "' ";
    for (const char* dt : {"1e-300", "1e300"}) {
        const auto r = run(base + "--dt " + dt + " '" + mesh.string() + "'");
        EXPECT_EQ(r.status, 2) << r.err;
        EXPECT_NE(r.err.find("--dt"), std::string::npos) << r.err;
        EXPECT_NE(r.err.find(std::string(dt[2] == '-' ? "overflow" : "underflow")), std::string::npos)
            << r.err;
        const auto at = r.err.find("must lie in [");
        ASSERT_NE(at, std::string::npos) << r.err;
        double a = 0, b = 0;
        ASSERT_EQ(std::sscanf(r.err.c_str() + at, "must lie in [%lf, %lf]", &a, &b), 2) << r.err;
        EXPECT_NEAR(a, dt_min, 1e-5 * dt_min);
        EXPECT_NEAR(b, dt_max, 1e-5 * dt_max);
        EXPECT_FALSE(fs::exists(m_dir / "out"));  // nothing written, not even the folder
    }
    // Just inside the range the bake works; just outside it is refused.
    char arg[64];
    for (const auto& [dt, status] : std::vector<std::pair<double, int>>{
             {dt_min * 1.001, 0}, {dt_min * 0.999, 2}, {dt_max * 0.999, 0}, {dt_max * 1.001, 2}}) {
        std::snprintf(arg, sizeof arg, "--dt %.17g ", dt);
        const auto r = run(base + "-q " + arg + "'" + mesh.string() + "'");
        EXPECT_EQ(r.status, status) << arg << '\n' << r.err;
    }
}

TEST_F(StabPrep, QuickstartOutputInTheReadmeIsWhatStabPrepPrints) {
    // The README's block after "The quickstart prints" against a run of the quickstart's
    // command (scripts/quickstart.sh), from the repository root; times and paths aside.
    const std::string readme = slurp(fs::path(STAB_SOURCE_DIR) / "README.md");
    const auto intro = readme.find("The quickstart prints");
    ASSERT_NE(intro, std::string::npos);
    const auto open = readme.find("```\n", intro);
    const auto close = readme.find("```\n", open + 4);
    ASSERT_NE(close, std::string::npos);
    const std::string block = readme.substr(open + 4, close - open - 4);
    const auto r = stab::test::run_tool(
        "/bin/sh", "-c \"cd '" + std::string(STAB_SOURCE_DIR) + "' && '" + STAB_PREP_EXE +
                       "' --scene samples/wedges/wedges.scene --output-dir '" + m_dir.string() + "'\"");
    ASSERT_EQ(r.status, 0) << r.err;
    // A word with a '/' is a path: only its file name counts; the time line's number and the
    // certificate's seconds (the word after "estimates,") are dropped.
    const auto normalised = [](const std::string& text) {
        std::istringstream in(text);
        std::string out, line;
        while (std::getline(in, line)) {
            std::istringstream words(line);
            std::string word, kept;
            bool time_line = false;
            std::string previous;
            for (int i = 0; words >> word; ++i) {
                if (i == 0 && word == "time")
                    time_line = true;
                const bool seconds = (time_line && i == 1) || previous == "estimates,";
                previous = word;
                if (seconds)
                    word = "<seconds>";
                if (word.find('/') != std::string::npos)
                    word = fs::path(word).filename().string();
                if (!kept.empty())
                    kept += ' ';
                kept += word;
            }
            out += line.substr(0, line.find_first_not_of(' ')) + kept + '\n';
        }
        return out;
    };
    EXPECT_EQ(normalised(r.out), normalised(block))
        << "update the README's quickstart block to what stab-prep prints";
    EXPECT_NE(r.out.find("stab_view.py"), std::string::npos) << r.out;  // how to open it in ParaView
}

#if STAB_WITH_VTK
TEST_F(StabPrep, EdgeRatioIsLongestOverShortestEdge) {
    // Verdict's edge ratio (ParaView's Mesh Quality): >= 1, about 19 on the sample's wedges.
    const auto r = run("-q --scene '" + (fs::path(STAB_SOURCE_DIR) / "samples/wedges/wedges.scene").string() +
                       "' --output-dir '" + m_dir.string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    vtkNew<vtkXMLUnstructuredGridReader> reader;
    reader->SetFileName((m_dir / "wedge_stack.classified.vtu").c_str());
    reader->Update();
    vtkUnstructuredGrid* g = reader->GetOutput();
    vtkDataArray* ratio = g->GetCellData()->GetArray("edge_ratio");
    vtkDataArray* cls = g->GetCellData()->GetArray("shape_class");
    ASSERT_NE(ratio, nullptr);
    ASSERT_NE(cls, nullptr);
    int wedges = 0;
    for (vtkIdType c = 0; c < g->GetNumberOfCells(); ++c) {
        vtkIdType n = 0;
        const vtkIdType* ids = nullptr;
        g->GetCellPoints(c, n, ids);
        ASSERT_EQ(n, 4);
        double lmin = 1e300, lmax = 0;
        for (int i = 0; i < 4; ++i)
            for (int j = i + 1; j < 4; ++j) {
                double p[3], q[3];
                g->GetPoint(ids[i], p);
                g->GetPoint(ids[j], q);
                const double l = std::sqrt((p[0] - q[0]) * (p[0] - q[0]) + (p[1] - q[1]) * (p[1] - q[1]) +
                                           (p[2] - q[2]) * (p[2] - q[2]));
                lmin = std::min(lmin, l);
                lmax = std::max(lmax, l);
            }
        EXPECT_GE(ratio->GetTuple1(c), 1.0) << c;
        EXPECT_NEAR(ratio->GetTuple1(c), lmax / lmin, 1e-12 * lmax / lmin) << c;
        if (cls->GetTuple1(c) == static_cast<double>(stab::ShapeClass::wedge)) {
            ++wedges;
            EXPECT_NEAR(ratio->GetTuple1(c), 19.0, 0.05 * 19.0) << c;
        } else {
            EXPECT_LT(ratio->GetTuple1(c), 2.0) << c;  // the well-shaped tets around them
        }
    }
    EXPECT_EQ(wedges, 6);
}
#endif
