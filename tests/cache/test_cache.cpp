// SPDX-License-Identifier: MIT
// Tests of the .stab cache: bit-exact round trips, determinism, and a loader that refuses
// every truncation, every single bit flip and every crafted inconsistency without crashing.

#include <gtest/gtest.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <csignal>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "stab/cache/cache.hpp"
#include "stab/core/error.hpp"

namespace fs = std::filesystem;
using namespace stab;
using namespace stab::cache;

namespace {

// Layout facts from docs/cache-format.md, restated here so that the tests check the document.
constexpr std::size_t header_size = 160;
constexpr std::size_t entry_size = 48;
constexpr std::size_t off_version = 8;
constexpr std::size_t off_endian = 12;
constexpr std::size_t off_scalar_size = 16;
constexpr std::size_t off_section_count = 24;
constexpr std::size_t off_node_count = 40;
constexpr std::size_t off_header_checksum = 152;

struct ModelShape {
    int nodes = 30;
    int tets = 40;
    bool filtered = true;
    bool constraints = true;
    bool fixed = true;
};

/// A synthetic model that passes the loader's checks (the geometry is random: the cache does
/// not look at it).
Model make_model(const ModelShape& s, unsigned seed = 7) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    auto pick = [&](int n) { return static_cast<std::int32_t>(rng() % static_cast<unsigned>(n)); };
    auto distinct4 = [&](std::vector<std::int32_t>& out) {
        std::int32_t q[4];
        for (int c = 0; c < 4; ++c) {
            bool again = true;
            while (again) {
                q[c] = pick(s.nodes);
                again = std::find(q, q + c, q[c]) != q + c;
            }
            out.push_back(q[c]);
        }
    };

    Model m;
    m.info.material = {2.0e5, 0.45, 1100.0};
    m.info.dt = 1.0e-3;
    m.info.stability_radius = 2.0;
    m.info.safety = 0.9;
    m.info.omega2_limit = std::pow(0.9 * 2.0 / 1.0e-3, 2);
    m.info.typical_edge = 0.05;
    for (int i = 0; i < 3 * s.nodes; ++i)
        m.rest_positions.push_back(unit(rng) - 0.5);
    for (int t = 0; t < s.tets; ++t)
        distinct4(m.tets);
    for (int i = 0; i < s.nodes; ++i)
        m.node_mass.push_back(0.01 + unit(rng));
    for (int t = 0; t < s.tets; ++t) {
        const bool filtered = s.filtered && t % 5 == 2;
        m.shape_class.push_back(static_cast<std::uint8_t>(rng() % shape_class_count));
        m.omega2.push_back(1.0e6 * unit(rng));
        m.filtered_modes.push_back(filtered ? static_cast<std::uint8_t>(1 + rng() % 6) : 0);
        m.constraint_kind.push_back(filtered && s.constraints
                                        ? static_cast<std::uint8_t>(1 + rng() % (constraint_kind_count - 1))
                                        : 0);
        if (filtered) {
            m.filtered.push_back(t);
            for (int k = 0; k < 144; ++k)
                m.filtered_stiffness.push_back(1.0e3 * (unit(rng) - 0.5));
        }
    }
    if (s.constraints) {
        for (int k = 0; k < 9; ++k) {
            std::int32_t a = pick(s.nodes), b = pick(s.nodes);
            while (b == a)
                b = pick(s.nodes);
            m.edge_nodes.push_back(std::min(a, b));
            m.edge_nodes.push_back(std::max(a, b));
            m.edge_rest.push_back(0.001 + unit(rng));
        }
        for (int k = 0; k < 3; ++k) {
            distinct4(m.height_nodes);
            m.height_rest.push_back(0.001 + unit(rng));
        }
        for (int k = 0; k < 2; ++k) {
            distinct4(m.volume_nodes);
            m.volume_rest.push_back(0.001 + unit(rng));
        }
    }
    if (s.fixed)
        for (int i = 0; i < s.nodes; ++i) {
            m.fixed.push_back(i % 7 == 0 ? 1 : 0);
            m.added_mass.push_back(0.3 * unit(rng) * m.node_mass[static_cast<std::size_t>(i)]);
        }
    if (s.filtered && s.constraints) {  // two modal constraints on each of the first two filtered elements
        m.info.treatment = Treatment::modal_constraints;
        m.info.selection = FilterSelection::certified;
        m.info.certified_lambda = 0.5 * m.info.omega2_limit;
        for (std::size_t f = 0; f < 2 && f < m.filtered.size(); ++f)
            for (int k = 0; k < 2; ++k) {
                m.modal_element.push_back(m.filtered[f]);
                for (int j = 0; j < 12; ++j)
                    m.modal_vectors.push_back(unit(rng) - 0.5);
            }
    }
    m.info.mesh_hash = mesh_hash(m.rest_positions, m.tets);
    m.info.settings_hash = settings_hash(m.info);
    return m;
}

template <class T>
bool bits_equal(const std::vector<T>& a, const std::vector<T>& b) {
    return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
}

template <class T>
bool bits_equal(const T& a, const T& b) {
    return std::memcmp(&a, &b, sizeof(T)) == 0;
}

void expect_same(const Model& a, const Model& b) {
    EXPECT_TRUE(bits_equal(a.info.material.young_modulus, b.info.material.young_modulus));
    EXPECT_TRUE(bits_equal(a.info.material.poisson_ratio, b.info.material.poisson_ratio));
    EXPECT_TRUE(bits_equal(a.info.material.density, b.info.material.density));
    EXPECT_TRUE(bits_equal(a.info.dt, b.info.dt));
    EXPECT_TRUE(bits_equal(a.info.stability_radius, b.info.stability_radius));
    EXPECT_TRUE(bits_equal(a.info.safety, b.info.safety));
    EXPECT_TRUE(bits_equal(a.info.omega2_limit, b.info.omega2_limit));
    EXPECT_TRUE(bits_equal(a.info.typical_edge, b.info.typical_edge));
    EXPECT_EQ(a.info.treatment, b.info.treatment);
    EXPECT_EQ(a.info.selection, b.info.selection);
    EXPECT_TRUE(bits_equal(a.info.certified_lambda, b.info.certified_lambda));
    EXPECT_TRUE(bits_equal(a.modal_element, b.modal_element));
    EXPECT_TRUE(bits_equal(a.modal_vectors, b.modal_vectors));
    EXPECT_EQ(a.info.mesh_hash, b.info.mesh_hash);
    EXPECT_EQ(a.info.settings_hash, b.info.settings_hash);
    EXPECT_TRUE(bits_equal(a.rest_positions, b.rest_positions));
    EXPECT_TRUE(bits_equal(a.tets, b.tets));
    EXPECT_TRUE(bits_equal(a.node_mass, b.node_mass));
    EXPECT_TRUE(bits_equal(a.shape_class, b.shape_class));
    EXPECT_TRUE(bits_equal(a.omega2, b.omega2));
    EXPECT_TRUE(bits_equal(a.filtered_modes, b.filtered_modes));
    EXPECT_TRUE(bits_equal(a.constraint_kind, b.constraint_kind));
    EXPECT_TRUE(bits_equal(a.filtered, b.filtered));
    EXPECT_TRUE(bits_equal(a.filtered_stiffness, b.filtered_stiffness));
    EXPECT_TRUE(bits_equal(a.edge_nodes, b.edge_nodes));
    EXPECT_TRUE(bits_equal(a.edge_rest, b.edge_rest));
    EXPECT_TRUE(bits_equal(a.height_nodes, b.height_nodes));
    EXPECT_TRUE(bits_equal(a.height_rest, b.height_rest));
    EXPECT_TRUE(bits_equal(a.volume_nodes, b.volume_nodes));
    EXPECT_TRUE(bits_equal(a.volume_rest, b.volume_rest));
    EXPECT_TRUE(bits_equal(a.fixed, b.fixed));
    EXPECT_TRUE(bits_equal(a.added_mass, b.added_mass));
}

std::vector<std::byte> slurp(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::vector<char> c((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    std::vector<std::byte> out(c.size());
    if (!c.empty())
        std::memcpy(out.data(), c.data(), c.size());
    return out;
}

void spit(const fs::path& p, std::span<const std::byte> bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
}

template <class T>
T get(const std::vector<std::byte>& b, std::size_t off) {
    T v;
    std::memcpy(&v, b.data() + off, sizeof(T));
    return v;
}

template <class T>
void put(std::vector<std::byte>& b, std::size_t off, T v) {
    std::memcpy(b.data() + off, &v, sizeof(T));
}

struct EntryView {
    std::size_t at;  // byte offset of the table entry
    std::uint32_t id;
    std::uint64_t count, offset, byte_size;
};

std::vector<EntryView> entries(const std::vector<std::byte>& b) {
    std::vector<EntryView> out;
    const auto n = get<std::uint32_t>(b, off_section_count);
    for (std::uint32_t i = 0; i < n; ++i) {
        const std::size_t at = header_size + i * entry_size;
        if (at + entry_size > b.size())
            break;
        out.push_back({at, get<std::uint32_t>(b, at), get<std::uint64_t>(b, at + 8),
                       get<std::uint64_t>(b, at + 16), get<std::uint64_t>(b, at + 24)});
    }
    return out;
}

EntryView entry(const std::vector<std::byte>& b, std::uint32_t id) {
    for (const EntryView& e : entries(b))
        if (e.id == id)
            return e;
    ADD_FAILURE() << "no section " << id;
    return {};
}

/// Recomputes every section checksum and the header checksum as docs/cache-format.md says,
/// so that a crafted change reaches the loader's consistency checks.
void reseal(std::vector<std::byte>& b) {
    for (const EntryView& e : entries(b))
        if (e.offset <= b.size() && e.byte_size <= b.size() - e.offset)
            put<std::uint64_t>(b, e.at + 32, XXH64(b.data() + e.offset, e.byte_size, 0));
    const std::size_t table_end = header_size + entries(b).size() * entry_size;
    XXH64_state_t s;
    XXH64_reset(&s, 0);
    XXH64_update(&s, b.data(), off_header_checksum);
    XXH64_update(&s, b.data() + header_size, table_end - header_size);
    put<std::uint64_t>(b, off_header_checksum, XXH64_digest(&s));
}

/// A fresh empty directory for one test, removed afterwards.
class TempDir {
public:
    TempDir() {
        const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
        m_path = fs::temp_directory_path() /
                 ("stab_cache_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
        fs::remove_all(m_path);
        fs::create_directories(m_path);
    }
    ~TempDir() {
        std::error_code ec;
        fs::permissions(m_path, fs::perms::owner_all, fs::perm_options::add, ec);
        fs::remove_all(m_path, ec);
    }
    const fs::path& path() const { return m_path; }
    std::vector<std::string> names() const {
        std::vector<std::string> out;
        for (const auto& e : fs::directory_iterator(m_path))
            out.push_back(e.path().filename().string());
        std::sort(out.begin(), out.end());
        return out;
    }

private:
    fs::path m_path;
};

Result<Model> load(const std::vector<std::byte>& b, const ReadOptions& o = {}) {
    return read_bytes(b, o, "test.stab");
}

/// The code of a refused load, none for a model: what the tests compare, also where a load that
/// should fail succeeds (error() of a model would abort the test).
std::optional<ErrorCode> code_of(const Result<Model>& r) {
    return r.ok() ? std::nullopt : std::optional<ErrorCode>(r.error().code);
}
/// The message of a refused load, empty for a model.
std::string message_of(const Result<Model>& r) { return r.ok() ? std::string() : r.error().message; }

}  // namespace

// --- round trips -----------------------------------------------------------------------------

TEST(Cache, RoundTripAllSections) {
    TempDir dir;
    const Model m = make_model({});
    const fs::path p = dir.path() / "model.stab";
    write(p, m);
    const Result<Model> r = read(p);
    ASSERT_TRUE(r.ok()) << message_of(r);
    expect_same(m, r.value());
    EXPECT_EQ(entries(slurp(p)).size(), 19u);
    EXPECT_EQ(dir.names(), std::vector<std::string>{"model.stab"});
}

TEST(Cache, RoundTripOptionalSectionsEmpty) {
    TempDir dir;
    const Model m =
        make_model({.nodes = 12, .tets = 9, .filtered = true, .constraints = false, .fixed = false});
    ASSERT_FALSE(m.filtered.empty());
    ASSERT_TRUE(m.edge_nodes.empty() && m.fixed.empty());
    write(dir.path() / "m.stab", m);
    const Result<Model> r = read(dir.path() / "m.stab");
    ASSERT_TRUE(r.ok()) << message_of(r);
    expect_same(m, r.value());
    EXPECT_EQ(entries(slurp(dir.path() / "m.stab")).size(), 9u);  // 7 always present + filtered + stiffness
}

TEST(Cache, RoundTripNoFilteredElements) {
    const Model m =
        make_model({.nodes = 8, .tets = 5, .filtered = false, .constraints = false, .fixed = false});
    const auto bytes = serialize(m);
    EXPECT_EQ(entries(bytes).size(), 7u);
    const Result<Model> r = load(bytes);
    ASSERT_TRUE(r.ok()) << message_of(r);
    EXPECT_TRUE(r.value().filtered.empty() && r.value().filtered_stiffness.empty());
    expect_same(m, r.value());
}

TEST(Cache, RoundTripLargerModel) {
    const Model m = make_model({.nodes = 5000, .tets = 20000}, 3);
    const Result<Model> r = load(serialize(m));
    ASSERT_TRUE(r.ok()) << message_of(r);
    expect_same(m, r.value());
}

TEST(Cache, SectionsAlignedAndPaddingZero) {
    const auto b = serialize(make_model({}));
    std::size_t end = header_size + entries(b).size() * entry_size;
    for (const EntryView& e : entries(b)) {
        EXPECT_EQ(e.offset % 64, 0u) << "section " << e.id;
        EXPECT_GE(e.offset, end);
        for (std::size_t i = end; i < e.offset; ++i)
            EXPECT_EQ(b[i], std::byte{0});
        end = e.offset + e.byte_size;
    }
    EXPECT_EQ(end, b.size());
    EXPECT_EQ(get<std::uint64_t>(b, 32), b.size());
}

TEST(Cache, WritesAreByteIdentical) {
    TempDir dir;
    const Model m = make_model({});
    const Model copy = m;
    write(dir.path() / "a.stab", m);
    write(dir.path() / "b.stab", copy);
    const auto a = slurp(dir.path() / "a.stab");
    EXPECT_EQ(a, slurp(dir.path() / "b.stab"));
    EXPECT_EQ(a, serialize(m));
    write(dir.path() / "a.stab", m);  // overwriting gives the same bytes again
    EXPECT_EQ(a, slurp(dir.path() / "a.stab"));
}

// --- hashes ----------------------------------------------------------------------------------

TEST(Cache, MeshHashFollowsItsDefinition) {
    const std::vector<double> x = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
    const std::vector<std::int32_t> t = {0, 1, 2, 3};
    static_assert(std::endian::native == std::endian::little,
                  "the reference below assumes a little-endian host");
    std::vector<std::byte> ref(16 + x.size() * 8 + t.size() * 4);
    put<std::uint64_t>(ref, 0, x.size());
    put<std::uint64_t>(ref, 8, t.size());
    std::memcpy(ref.data() + 16, x.data(), x.size() * 8);
    std::memcpy(ref.data() + 16 + x.size() * 8, t.data(), t.size() * 4);
    EXPECT_EQ(mesh_hash(x, t), XXH64(ref.data(), ref.size(), 0));

    // Splitting the same numbers differently between the arrays gives another hash.
    std::vector<std::int32_t> t2 = t;
    t2[0] = 1;
    EXPECT_NE(mesh_hash(x, t), mesh_hash(x, t2));
    EXPECT_NE(mesh_hash(x, t), mesh_hash(std::span(x).first(9), t));
}

TEST(Cache, SettingsHashCoversEveryField) {
    BakeInfo base;
    base.dt = 1e-3;
    const std::uint64_t h = settings_hash(base);
    EXPECT_EQ(h, settings_hash(base, std::span<const double>{}));
    EXPECT_EQ(h, settings_hash(base, std::span<const std::byte>{}));
    double BakeInfo::*fields[] = {&BakeInfo::dt, &BakeInfo::stability_radius, &BakeInfo::safety,
                                  &BakeInfo::omega2_limit, &BakeInfo::typical_edge};
    for (auto f : fields) {
        BakeInfo b = base;
        b.*f += 0.5;
        EXPECT_NE(settings_hash(b), h);
    }
    for (double Material::*f : {&Material::young_modulus, &Material::poisson_ratio, &Material::density}) {
        BakeInfo b = base;
        b.material.*f += 0.125;
        EXPECT_NE(settings_hash(b), h);
    }
    BakeInfo b = base;
    b.mesh_hash = 42;
    b.settings_hash = 43;
    EXPECT_EQ(settings_hash(b), h);
    const double extra[] = {1.0, 0.0};
    EXPECT_NE(settings_hash(base, extra), h);
}

// --- refusals: structure ---------------------------------------------------------------------

TEST(Cache, EveryTruncationIsRefused) {
    const auto full = serialize(make_model({.nodes = 10, .tets = 8}));
    for (std::size_t n = 0; n < full.size(); ++n) {
        const std::vector<std::byte> cut(full.begin(), full.begin() + static_cast<std::ptrdiff_t>(n));
        const Result<Model> r = load(cut);
        ASSERT_EQ(code_of(r), ErrorCode::truncated) << "cut at " << n << ": " << message_of(r);
        ASSERT_NE(message_of(r).find("test.stab"), std::string::npos);
    }
}

TEST(Cache, TruncatedFileOnDisk) {
    TempDir dir;
    const auto full = serialize(make_model({}));
    for (std::size_t n :
         {std::size_t{0}, std::size_t{5}, header_size - 1, full.size() / 2, full.size() - 1}) {
        spit(dir.path() / "t.stab", std::span(full).first(n));
        const Result<Model> r = read(dir.path() / "t.stab");
        EXPECT_EQ(code_of(r), ErrorCode::truncated) << n << ": " << message_of(r);
    }
}

TEST(Cache, EveryBitFlipIsRefused) {
    const auto good = serialize(make_model({.nodes = 10, .tets = 8}));
    ASSERT_TRUE(load(good).ok());
    std::size_t count[256] = {};
    auto bytes = good;
    for (std::size_t i = 0; i < bytes.size(); ++i) {
        for (int bit = 0; bit < 8; ++bit) {
            bytes[i] ^= std::byte{static_cast<unsigned char>(1u << bit)};
            const Result<Model> r = load(bytes);
            ASSERT_FALSE(r.ok()) << "flip of bit " << bit << " of byte " << i << " was accepted";
            ASSERT_FALSE(message_of(r).empty());
            ++count[static_cast<int>(r.error().code)];
            bytes[i] = good[i];
        }
    }
    EXPECT_GT(count[static_cast<int>(ErrorCode::bad_checksum)], 0u);
    EXPECT_GT(count[static_cast<int>(ErrorCode::bad_magic)], 0u);
    EXPECT_GT(count[static_cast<int>(ErrorCode::bad_section)], 0u);  // padding bytes
}

TEST(Cache, TreatmentAndSelectionCodesAreChecked) {
    // Bytes 136 and 137 of the header hold the Treatment and Selection codes (version 2).
    const auto good = serialize(make_model({}));
    EXPECT_EQ(static_cast<int>(good[136]), static_cast<int>(Treatment::modal_constraints));
    EXPECT_EQ(static_cast<int>(good[137]), static_cast<int>(FilterSelection::certified));
    for (const auto& [offset, code] : {std::pair{136, treatment_count}, std::pair{137, selection_count}}) {
        auto b = good;
        b[static_cast<std::size_t>(offset)] = std::byte{static_cast<unsigned char>(code)};
        reseal(b);
        const Result<Model> r = load(b);
        EXPECT_EQ(code_of(r), ErrorCode::inconsistent) << message_of(r);
        EXPECT_NE(message_of(r).find("out of range"), std::string::npos) << message_of(r);
    }
    // A modal constraint on an unfiltered element is refused by the writer.
    Model m = make_model({});
    m.modal_element[0] = 0;  // element 0 is unfiltered (t % 5 != 2)
    EXPECT_THROW(serialize(m), Exception);
}

TEST(Cache, WrongMagicIsRefused) {
    auto b = serialize(make_model({}));
    b[1] = std::byte{'X'};
    const Result<Model> r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_magic);
    EXPECT_NE(message_of(r).find("not a .stab cache"), std::string::npos) << message_of(r);

    std::vector<std::byte> text(300, std::byte{'a'});
    EXPECT_EQ(code_of(load(text)), ErrorCode::bad_magic);
}

TEST(Cache, WrongVersionIsRefused) {
    auto b = serialize(make_model({}));
    put<std::uint32_t>(b, off_version, format_version + 1);
    const Result<Model> r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_version);
    EXPECT_NE(message_of(r).find("format version " + std::to_string(format_version + 1)), std::string::npos)
        << message_of(r);
    EXPECT_NE(message_of(r).find("stab-prep"), std::string::npos) << message_of(r);
}

TEST(Cache, WrongEndiannessIsRefused) {
    auto b = serialize(make_model({}));
    put<std::uint32_t>(b, off_endian, 0x04030201u);
    Result<Model> r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_endianness);
    EXPECT_NE(message_of(r).find("other byte order"), std::string::npos) << message_of(r);
    put<std::uint32_t>(b, off_endian, 0x12345678u);
    r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_endianness);
    EXPECT_NE(message_of(r).find("endianness marker"), std::string::npos) << message_of(r);
}

TEST(Cache, WrongScalarSizeIsRefused) {
    auto b = serialize(make_model({}));
    put<std::uint16_t>(b, off_scalar_size, 4);
    Result<Model> r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_scalar_size);
    EXPECT_NE(message_of(r).find("scalar size 4"), std::string::npos) << message_of(r);
    b = serialize(make_model({}));
    put<std::uint16_t>(b, off_scalar_size + 2, 8);  // 64-bit indices
    r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_scalar_size);
    EXPECT_NE(message_of(r).find("index size 8"), std::string::npos) << message_of(r);
}

TEST(Cache, MeshAndSettingsMismatchAreRefused) {
    const Model m = make_model({});
    const auto b = serialize(m);
    EXPECT_TRUE(load(b, {.expected_mesh_hash = m.info.mesh_hash}).ok());
    EXPECT_TRUE(
        load(b, {.expected_mesh_hash = m.info.mesh_hash, .expected_settings_hash = m.info.settings_hash})
            .ok());

    const Model other = make_model({}, 99);
    Result<Model> r = load(b, {.expected_mesh_hash = other.info.mesh_hash});
    EXPECT_EQ(code_of(r), ErrorCode::mesh_mismatch);
    EXPECT_NE(message_of(r).find("another mesh"), std::string::npos) << message_of(r);
    EXPECT_FALSE(r.ok());

    r = load(b, {.expected_settings_hash = m.info.settings_hash ^ 1});
    EXPECT_EQ(code_of(r), ErrorCode::settings_mismatch);
    EXPECT_NE(message_of(r).find("other settings"), std::string::npos) << message_of(r);
}

TEST(Cache, TrailingBytesAreRefused) {
    auto b = serialize(make_model({}));
    b.push_back(std::byte{0});
    EXPECT_EQ(code_of(load(b)), ErrorCode::bad_section);
}

// --- refusals: crafted files with correct checksums ------------------------------------------

TEST(Cache, CraftedIndexOutOfRangeIsRefused) {
    const Model m = make_model({});
    auto b = serialize(m);
    const EntryView e = entry(b, 10);  // edge_nodes
    put<std::int32_t>(b, e.offset + 3 * 4, 1000);
    reseal(b);
    const Result<Model> r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::inconsistent);
    EXPECT_NE(message_of(r).find("'edge_nodes'"), std::string::npos) << message_of(r);
    EXPECT_NE(message_of(r).find("at byte " + std::to_string(e.offset + 12)), std::string::npos)
        << message_of(r);
    EXPECT_NE(message_of(r).find("out of range"), std::string::npos) << message_of(r);
}

TEST(Cache, CraftedInconsistenciesAreRefused) {
    const Model m = make_model({});
    const auto good = serialize(m);
    struct Case {
        const char* name;
        std::uint32_t section;
        std::function<void(std::vector<std::byte>&, const EntryView&)> patch;
        const char* expect;
    };
    const std::vector<Case> cases = {
        {"tet index", 2, [](auto& b, auto& e) { put<std::int32_t>(b, e.offset + 5 * 4, -1); },
         "out of range"},
        {"repeated node", 2,
         [](auto& b, auto& e) { put<std::int32_t>(b, e.offset + 4, get<std::int32_t>(b, e.offset)); },
         "repeats node"},
        {"moved node", 1, [](auto& b, auto& e) { put<double>(b, e.offset, 0.25); }, "mesh hash"},
        {"negative mass", 3, [](auto& b, auto& e) { put<double>(b, e.offset + 8, -1.0); }, "negative"},
        {"nan mass", 3, [](auto& b, auto& e) { put<double>(b, e.offset, std::nan("")); }, "not finite"},
        {"shape class code", 4, [](auto& b, auto& e) { b[e.offset + 3] = std::byte{7}; },
         "shape class code 7"},
        {"constraint code", 7, [](auto& b, auto& e) { b[e.offset + 2] = std::byte{200}; },
         "constraint kind code 200"},
        {"constraint on unfiltered", 7, [](auto& b, auto& e) { b[e.offset] = std::byte{1}; },
         "unfiltered element 0"},
        {"modes without filtered", 6, [](auto& b, auto& e) { b[e.offset + 1] = std::byte{2}; },
         "not in `filtered`"},
        {"too many modes", 6, [](auto& b, auto& e) { b[e.offset + 2] = std::byte{9}; },
         "filtered mode count code 9"},
        {"filtered out of order", 8,
         [](auto& b, auto& e) {
             const auto a = get<std::int32_t>(b, e.offset), c = get<std::int32_t>(b, e.offset + 4);
             put<std::int32_t>(b, e.offset, c);
             put<std::int32_t>(b, e.offset + 4, a);
         },
         "filtered"},
        {"inf stiffness", 9, [](auto& b, auto& e) { put<double>(b, e.offset + 80, INFINITY); }, "not finite"},
        {"edge order", 10,
         [](auto& b, auto& e) {
             const auto a = get<std::int32_t>(b, e.offset), c = get<std::int32_t>(b, e.offset + 4);
             put<std::int32_t>(b, e.offset, c);
             put<std::int32_t>(b, e.offset + 4, a);
         },
         "a < b"},
        {"zero rest length", 11, [](auto& b, auto& e) { put<double>(b, e.offset, 0.0); }, "not positive"},
        {"height node", 12, [](auto& b, auto& e) { put<std::int32_t>(b, e.offset, 30); }, "out of range"},
        {"volume rest", 15, [](auto& b, auto& e) { put<double>(b, e.offset, -2.0); }, "not positive"},
        {"fixed flag", 16, [](auto& b, auto& e) { b[e.offset] = std::byte{2}; }, "fixed flag code 2"},
        {"header node count", 1, [](auto& b, auto&) { put<std::uint64_t>(b, off_node_count, 31); },
         "31 nodes"},
        {"nan dt", 1, [](auto& b, auto&) { put<double>(b, 56 + 3 * 8, std::nan("")); }, "dt is not finite"},
    };
    for (const Case& c : cases) {
        auto b = good;
        c.patch(b, entry(b, c.section));
        reseal(b);
        const Result<Model> r = load(b);
        EXPECT_EQ(code_of(r), ErrorCode::inconsistent) << c.name << ": " << message_of(r);
        EXPECT_NE(message_of(r).find(c.expect), std::string::npos) << c.name << ": " << message_of(r);
        EXPECT_FALSE(r.ok());
    }
}

TEST(Cache, CraftedSectionTablesAreRefused) {
    const auto good = serialize(make_model({}));
    const auto es = entries(good);
    auto expect_bad = [](std::vector<std::byte> b, const char* what, ErrorCode s = ErrorCode::bad_section) {
        reseal(b);
        const Result<Model> r = load(b);
        EXPECT_EQ(code_of(r), s) << what << ": " << message_of(r);
    };
    {
        auto b = good;  // a count whose byte size count × 8 wraps around to 8
        put<std::uint64_t>(b, es[0].at + 8, (std::uint64_t{1} << 61) + 1);
        put<std::uint64_t>(b, es[0].at + 24, 8);
        expect_bad(b, "wrapping count");
    }
    {
        auto b = good;  // a huge but consistent count: refused before any allocation
        put<std::uint64_t>(b, es[0].at + 8, std::uint64_t{1} << 60);
        put<std::uint64_t>(b, es[0].at + 24, std::uint64_t{1} << 63);
        expect_bad(b, "huge count");
    }
    {
        auto b = good;  // a size that runs past the end
        put<std::uint64_t>(b, es.back().at + 8, es.back().count + 1000);
        put<std::uint64_t>(b, es.back().at + 24, es.back().byte_size + 1000);
        expect_bad(b, "past the end");
    }
    {
        auto b = good;  // overlapping sections
        put<std::uint64_t>(b, es[2].at + 16, es[1].offset);
        expect_bad(b, "overlap");
    }
    {
        auto b = good;  // a wrong scalar type
        put<std::uint8_t>(b, es[1].at + 4, 1);
        expect_bad(b, "type");
    }
    {
        auto b = good;  // duplicate ids
        put<std::uint32_t>(b, es[1].at, es[0].id);
        expect_bad(b, "duplicate id");
    }
    {
        auto b = good;  // an id this loader does not know, not flagged optional
        put<std::uint32_t>(b, es.back().at, 99);
        expect_bad(b, "unknown id");
    }
    {
        auto b = good;
        put<std::uint32_t>(b, off_section_count, 5000);
        expect_bad(b, "section count");
    }
    {
        auto b = good;  // a byte of padding that is not zero (before the first section that has some)
        std::size_t i = 1;
        while (i < es.size() && es[i].offset == es[i - 1].offset + es[i - 1].byte_size)
            ++i;
        ASSERT_LT(i, es.size());
        const std::size_t pad = es[i].offset - 1;
        b[pad] = std::byte{1};
        expect_bad(b, "padding");
    }
}

TEST(Cache, UnknownOptionalSectionIsSkipped) {
    Model m = make_model({});
    m.modal_element.clear();
    m.modal_vectors.clear();
    m.added_mass.clear();
    auto b = serialize(m);
    const auto es = entries(b);
    put<std::uint32_t>(b, es.back().at, 40);    // the `fixed` section renamed to a future optional id
    put<std::uint8_t>(b, es.back().at + 5, 1);  // flagged optional
    reseal(b);
    Result<Model> r = load(b);
    ASSERT_TRUE(r.ok()) << message_of(r);
    EXPECT_TRUE(r.value().fixed.empty());
    EXPECT_TRUE(bits_equal(r.value().filtered_stiffness, m.filtered_stiffness));
    {
        // An optional f64 section (count ≠ byte size) is skipped without reading past its buffer.
        Model n = make_model({.fixed = false});
        n.modal_element.clear();
        n.modal_vectors.clear();
        auto wide = serialize(n);
        const auto ws = entries(wide);
        ASSERT_EQ(ws.back().id, 15u);  // volume_rest, f64
        put<std::uint32_t>(wide, ws.back().at, 41);
        put<std::uint8_t>(wide, ws.back().at + 5, 1);
        reseal(wide);
        const Result<Model> w = load(wide);
        EXPECT_FALSE(w.ok());  // the model then lacks its volume rest values: refused, not crashed
        EXPECT_EQ(code_of(w), ErrorCode::inconsistent) << message_of(w);
    }

    put<std::uint8_t>(b, es.back().at + 5, 0);  // the same, required: refused
    reseal(b);
    r = load(b);
    EXPECT_EQ(code_of(r), ErrorCode::bad_section);
    EXPECT_NE(message_of(r).find("unknown required section"), std::string::npos) << message_of(r);
}

TEST(Cache, RandomGarbageNeverCrashes) {
    const auto good = serialize(make_model({.nodes = 10, .tets = 8}));
    std::mt19937 rng(1);
    for (int trial = 0; trial < 3000; ++trial) {
        auto b = good;
        const int changes = 1 + static_cast<int>(rng() % 8);
        for (int k = 0; k < changes; ++k)
            b[rng() % b.size()] = static_cast<std::byte>(rng());
        if (trial % 2)
            reseal(b);  // half of them reach the consistency checks
        const Result<Model> r = load(b);
        if (r.ok()) {
            EXPECT_FALSE(check_model(r.value()).has_value());  // a model the loader returns obeys its rules
        } else {
            EXPECT_FALSE(message_of(r).empty());
        }
    }
}

// --- I/O ---------------------------------------------------------------------------------------

TEST(Cache, MissingFileAndDirectoryGiveIoError) {
    TempDir dir;
    Result<Model> r = read(dir.path() / "missing.stab");
    EXPECT_EQ(code_of(r), ErrorCode::io);
    EXPECT_NE(message_of(r).find("missing.stab"), std::string::npos) << message_of(r);
    EXPECT_NE(message_of(r).find("No such file"), std::string::npos) << message_of(r);

    r = read(dir.path());
    EXPECT_EQ(code_of(r), ErrorCode::io);
    EXPECT_NE(message_of(r).find(dir.path().string()), std::string::npos) << message_of(r);
    EXPECT_NE(message_of(r).find("directory"), std::string::npos) << message_of(r);

    ASSERT_EQ(::mkfifo((dir.path() / "fifo.stab").c_str(), 0600), 0);  // must not block
    r = read(dir.path() / "fifo.stab");
    EXPECT_EQ(code_of(r), ErrorCode::io);
    EXPECT_NE(message_of(r).find("not a regular file"), std::string::npos) << message_of(r);

    spit(dir.path() / "empty.stab", {});
    EXPECT_EQ(code_of(read(dir.path() / "empty.stab")), ErrorCode::truncated);
    EXPECT_EQ(code_of(load({})), ErrorCode::truncated);
}

TEST(Cache, WriteRefusesAnInvalidModel) {
    TempDir dir;
    Model m = make_model({});
    m.tets[6] = 1000;
    m.info.mesh_hash = mesh_hash(m.rest_positions, m.tets);
    const fs::path p = dir.path() / "bad.stab";
    try {
        write(p, m);
        FAIL() << "no exception";
    } catch (const Exception& e) {
        const std::string msg = e.what();
        EXPECT_NE(msg.find(p.string()), std::string::npos) << msg;
        EXPECT_NE(msg.find("'tets', entry 6"), std::string::npos) << msg;
    }
    Model h = make_model({});
    h.info.mesh_hash ^= 1;
    EXPECT_THROW(write(p, h), Exception);
    Model empty;
    EXPECT_THROW(write(p, empty), Exception);
    EXPECT_TRUE(dir.names().empty());
}

TEST(Cache, FailedWriteLeavesTheTargetIntact) {
    TempDir dir;
    const fs::path target = dir.path() / "model.stab";
    const Model old_model = make_model({.nodes = 10, .tets = 8});
    write(target, old_model);
    const auto old_bytes = slurp(target);

    // A write that runs out of space: the file size limit stops it half-way.
    const Model big = make_model({.nodes = 2000, .tets = 4000});
    ASSERT_GT(serialize(big).size(), 64u * 1024);
    rlimit saved{};
    ASSERT_EQ(::getrlimit(RLIMIT_FSIZE, &saved), 0);
    const auto old_handler = std::signal(SIGXFSZ, SIG_IGN);
    rlimit small = saved;
    small.rlim_cur = 64 * 1024;
    ASSERT_EQ(::setrlimit(RLIMIT_FSIZE, &small), 0);
    bool threw = false;
    std::string msg;
    try {
        write(target, big);
    } catch (const Exception& e) {
        threw = true;
        msg = e.what();
    }
    ::setrlimit(RLIMIT_FSIZE, &saved);
    std::signal(SIGXFSZ, old_handler);
    EXPECT_TRUE(threw);
    EXPECT_NE(msg.find(target.string()), std::string::npos) << msg;
    EXPECT_EQ(slurp(target), old_bytes);
    EXPECT_EQ(dir.names(), std::vector<std::string>{"model.stab"});
    ASSERT_TRUE(read(target).ok());

    // The target is a directory.
    fs::create_directories(dir.path() / "sub.stab");
    EXPECT_THROW(write(dir.path() / "sub.stab", old_model), Exception);
    EXPECT_TRUE(fs::is_directory(dir.path() / "sub.stab"));
    EXPECT_EQ(dir.names(), (std::vector<std::string>{"model.stab", "sub.stab"}));

    // The directory does not exist.
    EXPECT_THROW(write(dir.path() / "nowhere" / "m.stab", old_model), Exception);
}

TEST(Cache, UnwritableDirectoryLeavesTheTargetIntact) {
    TempDir dir;
    const fs::path target = dir.path() / "model.stab";
    write(target, make_model({.nodes = 10, .tets = 8}));
    const auto old_bytes = slurp(target);
    fs::permissions(dir.path(), fs::perms::owner_read | fs::perms::owner_exec | fs::perms::group_read |
                                    fs::perms::group_exec | fs::perms::others_read | fs::perms::others_exec);
    const Model next = make_model({});
    if (::geteuid() != 0) {
        EXPECT_THROW(write(target, next), Exception);
    } else {
        // Root writes anywhere: try as an unprivileged user in a child process.
        const pid_t child = ::fork();
        ASSERT_GE(child, 0);
        if (child == 0) {
            if (::setgid(65534) != 0 || ::setuid(65534) != 0)
                ::_exit(2);
            try {
                write(target, next);
            } catch (const Exception& e) {
                ::_exit(std::string(e.what()).find("Permission denied") != std::string::npos ? 0 : 3);
            }
            ::_exit(1);
        }
        int status = 0;
        ASSERT_EQ(::waitpid(child, &status, 0), child);
        ASSERT_TRUE(WIFEXITED(status));
        if (WEXITSTATUS(status) == 2)
            GTEST_SKIP() << "cannot drop privileges";
        EXPECT_EQ(WEXITSTATUS(status), 0) << "the write did not fail with 'Permission denied'";
    }
    fs::permissions(dir.path(), fs::perms::owner_all);
    EXPECT_EQ(slurp(target), old_bytes);
    EXPECT_EQ(dir.names(), std::vector<std::string>{"model.stab"});
}

// A refused load read as a model is a caller's bug: value() aborts with the loader's code and
// message on stderr (stab/core/result.hpp) instead of handing out a model that is not there.
TEST(CacheDeathTest, ValueOfARefusedLoadAborts) {
    GTEST_FLAG_SET(death_test_style, "threadsafe");
    EXPECT_DEATH((void)load({}).value(), "value\\(\\) of a failed Result \\(truncated: test.stab: ");
}
