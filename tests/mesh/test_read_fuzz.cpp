// SPDX-License-Identifier: MIT
// Randomly damaged files: every read either succeeds or throws stab::Exception naming the file;
// nothing crashes, hangs or throws anything else. Run under the sanitizers preset to catch
// out-of-bounds reads as well.

#include <random>
#include <string>

#include <gtest/gtest.h>

#include "mesh_files.hpp"
#include "sanitizers.hpp"
#include "stab/config.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"
#if STAB_WITH_VTK
#include "stab/mesh/write.hpp"
#endif

namespace {

using namespace stab;
using namespace stab::test;
namespace fs = std::filesystem;

/// `text` with a few random edits: byte flips, deletions, duplications, digit changes.
std::string mutate(const std::string& text, std::mt19937& rng) {
    std::string s = text;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < edits && !s.empty(); ++k) {
        const std::size_t at = rng() % s.size();
        switch (rng() % 5) {
            case 0:
                s[at] = static_cast<char>(rng() & 0xff);
                break;
            case 1:
                s.erase(at, 1 + rng() % 8);
                break;
            case 2:
                s.insert(at, s.substr(at, 1 + rng() % 16));
                break;
            case 3:
                s[at] = static_cast<char>('0' + rng() % 10);
                break;
            default:
                s.insert(at, rng() % 2 ? "-" : "99999999999");
                break;
        }
    }
    return s;
}

void fuzz(const fs::path& file, const std::string& text, int rounds, unsigned seed) {
    rounds = lighter(rounds, 5);  // under the sanitizers: a fifth of the rounds
    std::mt19937 rng(seed);
    int refused = 0;
    for (int r = 0; r < rounds; ++r) {
        write_text(file, mutate(text, rng));
        try {
            const TetMesh mesh = mesh::read_mesh(file);
            for (const auto& t : mesh.tets)
                for (const auto v : t)
                    ASSERT_TRUE(v >= 0 && static_cast<std::size_t>(v) < mesh.points.size());
            ASSERT_TRUE(mesh.fixed.empty() || mesh.fixed.size() == mesh.points.size());
        } catch (const Exception& e) {
            ++refused;
            ASSERT_EQ(std::string(e.what()).rfind(file.parent_path().string(), 0), 0u) << e.what();
        }
    }
    EXPECT_GT(refused, rounds / 4) << "suspiciously many damaged files accepted";
}

TEST(ReadMeshFuzz, DamagedTextFiles) {
    TempDir dir;
    fuzz(dir / "f.msh", msh22_text(), 1500, 1);
    fuzz(dir / "f.msh", msh41_text(), 1500, 2);
    fuzz(dir / "f.mesh", medit_text(), 1500, 3);
    write_text(dir / "f.ele", tetgen_ele_text(1));
    fuzz(dir / "f.node", tetgen_node_text(1), 1000, 4);
    write_text(dir / "g.node", tetgen_node_text(0));
    fuzz(dir / "g.ele", tetgen_ele_text(0), 1000, 5);
}

#if STAB_WITH_VTK
TEST(ReadMeshFuzz, DamagedVtkFiles) {
    TempDir dir;
    fuzz(dir / "f.vtu", vtu_text(), 300, 6);
    fuzz(dir / "f.vtk", legacy_vtk_text(), 300, 7);
}

TEST(ReadMeshFuzz, DamagedCompressedVtu) {
    TempDir dir;
    // a binary, appended, zlib-compressed file as write_classified_vtu() writes it
    TetMesh cube = cube_mesh();
    stab::Model model;
    for (const auto& t : cube.tets)
        model.tets.insert(model.tets.end(), t.begin(), t.end());
    model.shape_class.assign(6, 1);
    model.omega2.assign(6, 4.0);
    model.filtered_modes.assign(6, 0);
    model.constraint_kind.assign(6, 0);
    const ElementMeasures measures{std::vector<double>(6, 1.0 / 6), std::vector<double>(6, 45.0),
                                   std::vector<double>(6, 90.0), std::vector<double>(6, 0.7)};
    mesh::write_classified_vtu(dir / "c.vtu", cube, model, measures);
    fuzz(dir / "f.vtu", read_text(dir / "c.vtu"), 400, 8);
}
#endif

}  // namespace
