// SPDX-License-Identifier: MIT
// The classified .vtu and the .pvd series, read back through VTK as ParaView reads them.

#include <cmath>
#include <csignal>
#include <sys/resource.h>

#include <gtest/gtest.h>
#include <vtkCellData.h>
#include <vtkDataArray.h>
#include <vtkFieldData.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkSmartPointer.h>
#include <vtkStringArray.h>
#include <vtkUnstructuredGrid.h>
#include <vtkXMLDataElement.h>
#include <vtkXMLDataParser.h>
#include <vtkXMLUnstructuredGridReader.h>

#include "mesh_files.hpp"
#include "stab/core/error.hpp"
#include "stab/mesh/read.hpp"
#include "stab/mesh/write.hpp"

namespace {

using namespace stab;
using namespace stab::test;
namespace fs = std::filesystem;

/// A model of `mesh` with distinct per-element values.
stab::Model model_of(const TetMesh& mesh) {
    stab::Model model;
    model.info.dt = 1e-3;
    model.info.stability_radius = 2;
    model.info.omega2_limit = std::pow(0.9 * 2 / 1e-3, 2);
    for (const auto& p : mesh.points)
        model.rest_positions.insert(model.rest_positions.end(), p.begin(), p.end());
    for (const auto& t : mesh.tets)
        model.tets.insert(model.tets.end(), t.begin(), t.end());
    model.node_mass.assign(mesh.points.size(), 0.5);
    const std::size_t nt = mesh.tets.size();
    for (std::size_t e = 0; e < nt; ++e) {
        model.shape_class.push_back(static_cast<std::uint8_t>(e % shape_class_count));
        model.omega2.push_back(1e6 * double(e + 1));
        model.filtered_modes.push_back(static_cast<std::uint8_t>(e % 3));
        model.constraint_kind.push_back(static_cast<std::uint8_t>(e % constraint_kind_count));
    }
    model.fixed = cube_fixed();
    model.fixed.resize(mesh.points.size(), 0);
    return model;
}

mesh::ElementMeasures measures_of(std::size_t nt) {
    mesh::ElementMeasures m;
    for (std::size_t e = 0; e < nt; ++e) {
        m.volume.push_back(1.0 / 6 + double(e));
        m.min_dihedral_deg.push_back(30 + double(e));
        m.max_dihedral_deg.push_back(120 + double(e));
        m.edge_ratio.push_back(1.5 + 0.25 * double(e));
    }
    return m;
}

vtkSmartPointer<vtkUnstructuredGrid> read_vtu(const fs::path& file) {
    auto reader = vtkSmartPointer<vtkXMLUnstructuredGridReader>::New();
    reader->SetFileName(file.string().c_str());
    reader->Update();
    vtkSmartPointer<vtkUnstructuredGrid> grid = reader->GetOutput();
    return grid;
}

TEST(WriteClassified, ReadBackEveryArrayWithLengthTypeAndNames) {
    TempDir dir;
    const TetMesh mesh = cube_mesh();
    const stab::Model model = model_of(mesh);
    const auto measures = measures_of(mesh.tets.size());
    const fs::path out = dir / "cube.classified.vtu";
    mesh::write_classified_vtu(out, mesh, model, measures);

    const auto grid = read_vtu(out);
    ASSERT_EQ(grid->GetNumberOfPoints(), 8);
    ASSERT_EQ(grid->GetNumberOfCells(), 6);
    for (vtkIdType i = 0; i < 6; ++i)
        EXPECT_EQ(grid->GetCellType(i), VTK_TETRA);

    struct Expected {
        const char* name;
        int type;
    };
    const Expected arrays[] = {{"shape_class", VTK_UNSIGNED_CHAR},
                               {"omega2_max", VTK_DOUBLE},
                               {"dt_crit", VTK_DOUBLE},
                               {"filtered_modes", VTK_UNSIGNED_CHAR},
                               {"constraint_kind", VTK_UNSIGNED_CHAR},
                               {"volume", VTK_DOUBLE},
                               {"min_dihedral_deg", VTK_DOUBLE},
                               {"max_dihedral_deg", VTK_DOUBLE},
                               {"edge_ratio", VTK_DOUBLE}};
    vtkCellData* cd = grid->GetCellData();
    for (const auto& [name, type] : arrays) {
        vtkDataArray* a = cd->GetArray(name);
        ASSERT_NE(a, nullptr) << name;
        EXPECT_EQ(a->GetNumberOfTuples(), 6) << name;
        EXPECT_EQ(a->GetNumberOfComponents(), 1) << name;
        EXPECT_EQ(a->GetDataType(), type) << name;
    }
    for (vtkIdType e = 0; e < 6; ++e) {
        const auto i = static_cast<std::size_t>(e);
        EXPECT_EQ(cd->GetArray("shape_class")->GetTuple1(e), model.shape_class[i]);
        EXPECT_EQ(cd->GetArray("omega2_max")->GetTuple1(e), model.omega2[i]);
        EXPECT_DOUBLE_EQ(cd->GetArray("dt_crit")->GetTuple1(e), 2 / std::sqrt(model.omega2[i]));
        EXPECT_EQ(cd->GetArray("filtered_modes")->GetTuple1(e), model.filtered_modes[i]);
        EXPECT_EQ(cd->GetArray("constraint_kind")->GetTuple1(e), model.constraint_kind[i]);
        EXPECT_EQ(cd->GetArray("volume")->GetTuple1(e), measures.volume[i]);
        EXPECT_EQ(cd->GetArray("min_dihedral_deg")->GetTuple1(e), measures.min_dihedral_deg[i]);
        EXPECT_EQ(cd->GetArray("max_dihedral_deg")->GetTuple1(e), measures.max_dihedral_deg[i]);
        EXPECT_EQ(cd->GetArray("edge_ratio")->GetTuple1(e), measures.edge_ratio[i]);
    }

    vtkDataArray* fixed = grid->GetPointData()->GetArray("fixed");
    ASSERT_NE(fixed, nullptr);
    EXPECT_EQ(fixed->GetDataType(), VTK_UNSIGNED_CHAR);
    ASSERT_EQ(fixed->GetNumberOfTuples(), 8);
    for (vtkIdType i = 0; i < 8; ++i)
        EXPECT_EQ(fixed->GetTuple1(i), model.fixed[static_cast<std::size_t>(i)]);

    auto* shape_names =
        vtkStringArray::SafeDownCast(grid->GetFieldData()->GetAbstractArray("shape_class_names"));
    ASSERT_NE(shape_names, nullptr);
    ASSERT_EQ(shape_names->GetNumberOfValues(), shape_class_count);
    for (int i = 0; i < shape_class_count; ++i)
        EXPECT_EQ(shape_names->GetValue(i), shape_class_name(static_cast<ShapeClass>(i)));
    auto* kind_names =
        vtkStringArray::SafeDownCast(grid->GetFieldData()->GetAbstractArray("constraint_kind_names"));
    ASSERT_NE(kind_names, nullptr);
    ASSERT_EQ(kind_names->GetNumberOfValues(), constraint_kind_count);
    for (int i = 0; i < constraint_kind_count; ++i)
        EXPECT_EQ(kind_names->GetValue(i), constraint_kind_name(static_cast<ConstraintKind>(i)));
    ASSERT_NE(grid->GetFieldData()->GetArray("dt"), nullptr);
    EXPECT_EQ(grid->GetFieldData()->GetArray("dt")->GetTuple1(0), 1e-3);

    // and read_mesh() reads it back as the mesh it came from
    const TetMesh back = mesh::read_mesh(out);
    EXPECT_EQ(back.points, mesh.points);
    EXPECT_EQ(back.tets, mesh.tets);
    EXPECT_EQ(back.fixed, model.fixed);
}

TEST(WriteClassified, TruncatedBinaryFileIsAReadError) {
    TempDir dir;
    const TetMesh mesh = cube_mesh();
    const fs::path good = dir / "good.vtu";
    mesh::write_classified_vtu(good, mesh, model_of(mesh), measures_of(6));
    const std::string bytes = read_text(good);
    for (const double fraction : {0.05, 0.3, 0.6, 0.8, 0.95, 0.99}) {
        const fs::path cut = dir / "cut.vtu";
        write_text(cut, bytes.substr(0, static_cast<std::size_t>(fraction * double(bytes.size()))));
        try {
            mesh::read_mesh(cut);
            ADD_FAILURE() << "truncated at " << fraction << ": read without an error";
        } catch (const Exception& e) {
            EXPECT_EQ(std::string(e.what()).rfind(cut.string() + ": ", 0), 0u) << e.what();
        }
    }
}

// The hybrid treatment's added mass is a point array, there only when the bake added mass.
TEST(WriteClassified, AddedMassIsAPointArrayWhenTheBakeAddedMass) {
    TempDir dir;
    const TetMesh mesh = cube_mesh();
    stab::Model model = model_of(mesh);
    mesh::write_classified_vtu(dir / "none.vtu", mesh, model, measures_of(6));
    EXPECT_EQ(read_vtu(dir / "none.vtu")->GetPointData()->GetArray("added_mass"), nullptr);
    model.added_mass.assign(8, 0.0);
    model.added_mass[3] = 0.25;
    model.added_mass[6] = 1e-9;
    mesh::write_classified_vtu(dir / "mass.vtu", mesh, model, measures_of(6));
    const auto grid = read_vtu(dir / "mass.vtu");
    vtkDataArray* a = grid->GetPointData()->GetArray("added_mass");
    ASSERT_NE(a, nullptr);
    EXPECT_EQ(a->GetDataType(), VTK_DOUBLE);
    ASSERT_EQ(a->GetNumberOfTuples(), 8);
    for (vtkIdType i = 0; i < 8; ++i)
        EXPECT_EQ(a->GetTuple1(i), model.added_mass[static_cast<std::size_t>(i)]) << "node " << i;
    model.added_mass.resize(7);
    EXPECT_THROW(mesh::write_classified_vtu(dir / "bad.vtu", mesh, model, measures_of(6)), Exception);
    EXPECT_FALSE(fs::exists(dir / "bad.vtu"));
}

TEST(WriteClassified, NoFixedArrayWithoutFixedNodes) {
    TempDir dir;
    const TetMesh mesh = cube_mesh();
    stab::Model model = model_of(mesh);
    model.fixed.clear();
    mesh::write_classified_vtu(dir / "c.vtu", mesh, model, measures_of(6));
    EXPECT_EQ(read_vtu(dir / "c.vtu")->GetPointData()->GetArray("fixed"), nullptr);
}

bool only_file_in(const fs::path& dir, const fs::path& file) {
    for (const auto& entry : fs::directory_iterator(dir))
        if (entry.path() != file)
            return false;
    return true;
}

TEST(WriteClassified, FailedWriteLeavesExistingFileIntact) {
    TempDir dir;
    const fs::path out = dir / "keep.vtu";
    write_text(out, "previous contents");
    const TetMesh mesh = cube_mesh();
    const stab::Model model = model_of(mesh);

    // inconsistent input: refused before anything is written
    auto short_measures = measures_of(5);
    EXPECT_THROW(mesh::write_classified_vtu(out, mesh, model, short_measures), Exception);
    stab::Model short_model = model;
    short_model.omega2.pop_back();
    try {
        mesh::write_classified_vtu(out, mesh, short_model, measures_of(6));
        ADD_FAILURE() << "no error";
    } catch (const Exception& e) {
        EXPECT_NE(std::string(e.what()).find("keep.vtu: model omega2 has 5 values, expected 6"),
                  std::string::npos)
            << e.what();
    }
    EXPECT_EQ(read_text(out), "previous contents");

    // a write that fails halfway (file size limit, as on a full disk)
    TetMesh big;
    for (int k = 0; k < 4000; ++k) {
        const auto base = static_cast<std::int32_t>(big.points.size());
        for (int i = 0; i < 8; ++i) {
            auto p = cube_point(i);
            p[0] += 2.0 * k + 1e-7 * i * k;
            big.points.push_back(p);
        }
        for (const auto& t : cube_tets())
            big.tets.push_back({t[0] + base, t[1] + base, t[2] + base, t[3] + base});
    }
    const stab::Model big_model = model_of(big);
    const auto big_measures = measures_of(big.tets.size());
    rlimit old{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &old), 0);
    const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
    rlimit small = old;
    small.rlim_cur = 20000;
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
    bool threw = false;
    try {
        mesh::write_classified_vtu(out, big, big_model, big_measures);
    } catch (const Exception& e) {
        threw = true;
        EXPECT_NE(std::string(e.what()).find(out.string()), std::string::npos) << e.what();
    }
    ::setrlimit(RLIMIT_FSIZE, &old);
    std::signal(SIGXFSZ, old_handler);
    EXPECT_TRUE(threw);
    EXPECT_EQ(read_text(out), "previous contents");
    EXPECT_TRUE(only_file_in(dir.path(), out)) << "a temporary file was left behind";

    // the target is a directory, or in a directory that does not exist
    fs::create_directories(dir / "folder.vtu");
    EXPECT_THROW(mesh::write_classified_vtu(dir / "folder.vtu", mesh, model, measures_of(6)), Exception);
    EXPECT_TRUE(fs::is_directory(dir / "folder.vtu"));
    EXPECT_THROW(mesh::write_classified_vtu(dir / "no" / "such" / "x.vtu", mesh, model, measures_of(6)),
                 Exception);

    // and the same write without the limit succeeds and replaces the file
    mesh::write_classified_vtu(out, big, big_model, big_measures);
    EXPECT_EQ(read_vtu(out)->GetNumberOfCells(), static_cast<vtkIdType>(big.tets.size()));
}

TEST(PvdSeries, FramesReadableAndCollectionListsEveryFrame) {
    TempDir dir;
    const TetMesh mesh = cube_mesh();
    const stab::Model model = model_of(mesh);
    const fs::path out = dir / "run";
    mesh::PvdSeriesWriter series(out, "cube", model);
    const double times[] = {0.0, 0.01, 0.02};
    for (int f = 0; f < 3; ++f) {
        std::vector<double> x = model.rest_positions, u(x.size()), v(x.size(), double(f));
        for (std::size_t i = 0; i < x.size(); ++i) {
            u[i] = 0.1 * f * double(i % 3 == 2);
            x[i] += u[i];
        }
        std::vector<double> violation(6, 1e-3 * f);
        if (f == 1)
            series.write_frame(times[f], x, u, v, model.shape_class, violation);
        else
            series.write_frame(times[f], x, u, v, model.shape_class, {});
    }
    EXPECT_EQ(series.frame_count(), 3u);
    const fs::path pvd = series.finish();
    EXPECT_EQ(pvd, out / "cube.pvd");

    const auto grid = read_vtu(out / "cube_000001.vtu");
    ASSERT_EQ(grid->GetNumberOfPoints(), 8);
    ASSERT_EQ(grid->GetNumberOfCells(), 6);
    double p[3];
    grid->GetPoints()->GetPoint(7, p);
    EXPECT_DOUBLE_EQ(p[2], 1.1);
    for (const char* name : {"displacement", "velocity"}) {
        vtkDataArray* a = grid->GetPointData()->GetArray(name);
        ASSERT_NE(a, nullptr) << name;
        EXPECT_EQ(a->GetNumberOfComponents(), 3);
        EXPECT_EQ(a->GetNumberOfTuples(), 8);
    }
    EXPECT_EQ(grid->GetPointData()->GetArray("velocity")->GetComponent(3, 1), 1.0);
    ASSERT_NE(grid->GetCellData()->GetArray("shape_class"), nullptr);
    ASSERT_NE(grid->GetCellData()->GetArray("constraint_violation"), nullptr);
    EXPECT_EQ(grid->GetCellData()->GetArray("constraint_violation")->GetTuple1(5), 1e-3);
    EXPECT_EQ(read_vtu(out / "cube_000002.vtu")->GetCellData()->GetArray("constraint_violation"), nullptr);

    auto parser = vtkSmartPointer<vtkXMLDataParser>::New();
    parser->SetFileName(pvd.string().c_str());
    ASSERT_EQ(parser->Parse(), 1) << "the .pvd is not well-formed XML";
    vtkXMLDataElement* root = parser->GetRootElement();
    ASSERT_NE(root, nullptr);
    EXPECT_STREQ(root->GetName(), "VTKFile");
    EXPECT_STREQ(root->GetAttribute("type"), "Collection");
    vtkXMLDataElement* collection = root->FindNestedElementWithName("Collection");
    ASSERT_NE(collection, nullptr);
    ASSERT_EQ(collection->GetNumberOfNestedElements(), 3);
    for (int f = 0; f < 3; ++f) {
        vtkXMLDataElement* ds = collection->GetNestedElement(f);
        EXPECT_STREQ(ds->GetName(), "DataSet");
        double t = -1;
        ASSERT_TRUE(ds->GetScalarAttribute("timestep", t));
        EXPECT_EQ(t, times[f]);
        const char* file = ds->GetAttribute("file");
        ASSERT_NE(file, nullptr);
        EXPECT_TRUE(fs::exists(out / file)) << file;
    }
}

TEST(PvdSeries, WrongLengthsAreErrors) {
    TempDir dir;
    const TetMesh mesh = cube_mesh();
    const stab::Model model = model_of(mesh);
    mesh::PvdSeriesWriter series(dir.path(), "s", model);
    std::vector<double> x = model.rest_positions;
    EXPECT_THROW(series.write_frame(0, std::span<const double>(x).first(9), {}, {}, {}, {}), Exception);
    EXPECT_THROW(series.write_frame(0, x, std::vector<double>(3), {}, {}, {}), Exception);
    EXPECT_THROW(series.write_frame(0, x, {}, {}, std::vector<std::uint8_t>(5), {}), Exception);
    EXPECT_EQ(series.frame_count(), 0u);
    series.write_frame(0, x, {}, {}, {}, {});
    EXPECT_EQ(series.frame_count(), 1u);
    const std::vector<std::int32_t> bad_tets = {0, 1, 2, 9};
    EXPECT_THROW(mesh::PvdSeriesWriter(dir.path(), "t", bad_tets, 8), Exception);
    write_text(dir / "a_file", "x");
    EXPECT_THROW(mesh::PvdSeriesWriter(dir / "a_file" / "sub", "t", model), Exception);
    EXPECT_THROW(mesh::PvdSeriesWriter(dir.path(), "a/b", model), Exception);
}

TEST(PvdSeries, DestructorWritesTheCollection) {
    TempDir dir;
    const stab::Model model = model_of(cube_mesh());
    {
        mesh::PvdSeriesWriter series(dir.path(), "auto", model);
        series.write_frame(0.5, model.rest_positions, {}, {}, {}, {});
    }
    EXPECT_NE(read_text(dir / "auto.pvd").find("timestep=\"0.5\""), std::string::npos);
}

}  // namespace
