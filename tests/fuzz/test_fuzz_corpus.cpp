// SPDX-License-Identifier: MIT
// Replays every fuzz target's checked-in seed corpus (tests/fuzz/corpus/<target>/) and the
// inputs that once crashed or broke a contract (tests/fuzz/regressions/<target>/) through the
// same bodies the libFuzzer programs run, so that ctest keeps the fixes fixed.

#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "fuzz_bodies.hpp"
#include "stab/config.hpp"

namespace {

namespace fs = std::filesystem;
using stab::fuzz::Target;

std::vector<fs::path> inputs(Target t, const char* kind) {
    std::vector<fs::path> v;
    const fs::path dir =
        fs::path(STAB_SOURCE_DIR) / "tests/fuzz" / kind / std::string(stab::fuzz::target_name(t));
    if (fs::is_directory(dir))
        for (const auto& e : fs::directory_iterator(dir))
            if (e.is_regular_file())
                v.push_back(e.path());
    std::sort(v.begin(), v.end());
    return v;
}

void replay(Target t, const char* kind) {
    for (const auto& file : inputs(t, kind)) {
        std::ifstream in(file, std::ios::binary);
        const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
        EXPECT_TRUE(stab::fuzz::run_one(t, reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size()))
            << file;
    }
}

class FuzzCorpus : public ::testing::TestWithParam<Target> {};

TEST_P(FuzzCorpus, SeedsAndRegressionsKeepTheContract) {
#if !STAB_WITH_VTK
    if (GetParam() == Target::vtu || GetParam() == Target::vtk)
        GTEST_SKIP() << "built without VTK";
#endif
    const auto seeds = inputs(GetParam(), "corpus");
    EXPECT_FALSE(seeds.empty()) << "no seed corpus for " << stab::fuzz::target_name(GetParam());
    replay(GetParam(), "corpus");
    replay(GetParam(), "regressions");
}

INSTANTIATE_TEST_SUITE_P(Targets, FuzzCorpus,
                         ::testing::Values(Target::cache, Target::msh, Target::tetgen, Target::medit,
                                           Target::vtu, Target::vtk),
                         [](const auto& p) { return std::string(stab::fuzz::target_name(p.param)); });

}  // namespace

#if STAB_WITH_VTK
// How the seed corpus was made (run by hand after a format change, then commit the files):
//   build/release/tests/fuzz/test_fuzz_corpus --gtest_also_run_disabled_tests
//     --gtest_filter='*DISABLED_WriteSeeds'
#include <vtkNew.h>
#include <vtkUnstructuredGrid.h>
#include <vtkUnstructuredGridWriter.h>
#include <vtkXMLUnstructuredGridReader.h>
#include <vtkXMLUnstructuredGridWriter.h>

#include "mesh_files.hpp"
#include "stab/bake/bake.hpp"
#include "stab/bake/validate.hpp"
#include "stab/cache/cache.hpp"
#include "stab/mesh/write.hpp"

namespace {

void put(Target t, const std::string& name, const std::string& bytes) {
    const fs::path dir =
        fs::path(STAB_SOURCE_DIR) / "tests/fuzz/corpus" / std::string(stab::fuzz::target_name(t));
    fs::create_directories(dir);
    stab::test::write_text(dir / name, bytes);
}

TEST(FuzzCorpusSeeds, DISABLED_WriteSeeds) {
    using namespace stab::test;
    put(Target::msh, "cube22.msh", msh22_text());
    put(Target::msh, "cube41.msh", msh41_text());
    put(Target::medit, "cube.mesh", medit_text());
    put(Target::tetgen, "cube1", tetgen_node_text(1) + "#ele\n" + tetgen_ele_text(1));
    put(Target::tetgen, "cube0", tetgen_node_text(0) + "#ele\n" + tetgen_ele_text(0));
    put(Target::vtu, "cube_ascii.vtu", vtu_text());
    put(Target::vtk, "cube_ascii.vtk", legacy_vtk_text());

    TempDir dir;
    stab::TetMesh cube = cube_mesh();
    stab::bake::ValidateOptions reorient;
    reorient.reorient = true;  // the test cube is not oriented
    stab::bake::validate(cube, reorient);
    stab::bake::Settings settings;
    settings.dt = 1e-3;
    stab::ElementMeasures measures;
    const auto model = stab::bake::bake(cube, settings, nullptr, &measures);
    const auto bytes = stab::cache::serialize(model);
    put(Target::cache, "cube.stab", std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
    stab::mesh::write_classified_vtu(dir / "c.vtu", cube, model, measures);  // LZ4, appended raw, UInt64
    put(Target::vtu, "cube_classified.vtu", read_text(dir / "c.vtu"));

    vtkNew<vtkXMLUnstructuredGridReader> reader;
    reader->SetFileName((dir / "c.vtu").c_str());
    reader->Update();
    vtkNew<vtkXMLUnstructuredGridWriter> xml;
    xml->SetInputData(reader->GetOutput());
    xml->SetFileName((dir / "z.vtu").c_str());
    xml->SetDataModeToBinary();  // inline base64, zlib, UInt32 headers
    xml->SetCompressorTypeToZLib();
    xml->SetHeaderTypeToUInt32();
    ASSERT_EQ(xml->Write(), 1);
    put(Target::vtu, "cube_inline_zlib.vtu", read_text(dir / "z.vtu"));
    xml->SetFileName((dir / "l.vtu").c_str());
    xml->SetDataModeToAppended();  // appended base64, LZMA
    xml->EncodeAppendedDataOn();
    xml->SetCompressorTypeToLZMA();
    ASSERT_EQ(xml->Write(), 1);
    put(Target::vtu, "cube_base64_lzma.vtu", read_text(dir / "l.vtu"));
    vtkNew<vtkUnstructuredGridWriter> legacy;
    legacy->SetInputData(reader->GetOutput());
    legacy->SetFileName((dir / "b.vtk").c_str());
    legacy->SetFileTypeToBinary();
    ASSERT_EQ(legacy->Write(), 1);
    put(Target::vtk, "cube_binary.vtk", read_text(dir / "b.vtk"));
}

}  // namespace
#endif
