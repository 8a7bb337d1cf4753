// SPDX-License-Identifier: MIT
// Scenes with cuts through stab-run: the sample cut cube runs, cuts once at 0.3 s and writes a
// series whose frames change topology; bad [cut] lines are refused with the key named.

#include <fstream>
#include <iterator>
#include <regex>
#include <string>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "run_tool.hpp"

namespace {

using stab::test::run_tool;

class CutTools : public stab::test::TempDirTest {};

std::string scene(const char* name) { return std::string(STAB_SOURCE_DIR) + "/samples/cube/" + name; }

// NumberOfCells of a .vtu (its XML header; the data may be appended binary).
long cells(const std::filesystem::path& vtu) {
    std::ifstream in(vtu, std::ios::binary);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::smatch m;
    if (!std::regex_search(text, m, std::regex("NumberOfCells=\"([0-9]+)\"")))
        return -1;
    return std::stol(m[1]);
}

TEST_F(CutTools, CutCubeSampleCutsOnceAndTheSeriesChangesTopology) {
    const auto r =
        run_tool(STAB_RUN_EXE, "--scene '" + scene("cube-cut.scene") +
                                   "' --duration 0.35 --json --quiet --output-dir '" + dir().string() + "'");
    ASSERT_EQ(r.status, 0) << r.err;
    const auto j = nlohmann::json::parse(r.out);
    EXPECT_EQ(j["cuts"].get<int>(), 1);
    EXPECT_GT(j["tets"].get<int>(), 1296);
    EXPECT_GT(j["filtered"].get<int>(), 0);
    EXPECT_DOUBLE_EQ(j["dt"].get<double>(), 1e-3);
#if STAB_WITH_VTK_BUILD
    // Frames at 60 per second: frame 0 before the cut, the last after it.
    EXPECT_EQ(cells(dir() / "cube_000000.vtu"), 1296);
    EXPECT_EQ(cells(dir() / "cube_000020.vtu"), j["tets"].get<long>());
#endif
}

TEST_F(CutTools, BadCutLinesNameTheKey) {
    const std::string base = "--scene '" + scene("cube.scene") + "' --duration 0.01 --quiet --output-dir '" +
                             dir().string() + "' ";
    auto r = run_tool(STAB_RUN_EXE, base + "--cut-plane '0.1 0 0 0 1'");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("cut.plane"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("normal"), std::string::npos) << r.err;
    r = run_tool(STAB_RUN_EXE, base + "--cut-blade '0.1 0 0 0 1 1'");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("7 finite numbers"), std::string::npos) << r.err;
    r = run_tool(STAB_RUN_EXE, base + "--cut-blade '0.2 0 0 0 1 1 1' --cut-blade '0.1 0 0 0 1 1 1'");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("strictly"), std::string::npos) << r.err;
    r = run_tool(STAB_RUN_EXE, base + "--cut-snap 0.5");
    EXPECT_EQ(r.status, 2);
    EXPECT_NE(r.err.find("cut.snap"), std::string::npos) << r.err;
}

}  // namespace
