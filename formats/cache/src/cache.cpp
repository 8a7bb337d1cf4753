/// The `.stab` writer and loader. Layout: docs/cache-format.md.
///
/// Why the loader is shaped so: every number read from the file is checked before it is used
/// as a size, an offset or an index, with arithmetic that cannot overflow, so that a truncated,
/// corrupted or hostile file is refused instead of crashing the host. It never allocates more
/// than the file's own size. Sections are read straight into the Model's vectors (no second
/// copy of a large file). The writer runs the same model checks (stab::check_model), so that it
/// never produces a file the loader refuses. A load returns a Result<Model> (stab/core/result.hpp).

#include "stab/cache/cache.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <new>
#include <system_error>
#include <type_traits>
#include <utility>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#define XXH_INLINE_ALL
#include <xxhash.h>

#include "stab/core/error.hpp"

namespace stab::cache {
namespace {

// ---------------------------------------------------------------------------------------------
// Layout constants (docs/cache-format.md).

constexpr std::array<unsigned char, 8> magic_bytes = {0x89, 'S', 'T', 'A', 'B', 0x0D, 0x0A, 0x1A};
constexpr std::uint32_t endian_marker = 0x01020304u;
constexpr std::uint32_t endian_marker_swapped = 0x04030201u;
constexpr std::uint16_t scalar_size = sizeof(double);
constexpr std::uint16_t index_size = sizeof(std::int32_t);
constexpr std::uint64_t header_size = 160;
constexpr std::uint64_t entry_size = 48;
constexpr std::uint64_t alignment = 64;
constexpr std::uint64_t max_sections = 1024;

// Header field offsets.
constexpr std::size_t off_magic = 0;
constexpr std::size_t off_version = 8;
constexpr std::size_t off_endian = 12;
constexpr std::size_t off_scalar_size = 16;
constexpr std::size_t off_index_size = 18;
constexpr std::size_t off_header_size = 20;
constexpr std::size_t off_section_count = 24;
constexpr std::size_t off_entry_size = 28;
constexpr std::size_t off_file_size = 32;
constexpr std::size_t off_node_count = 40;
constexpr std::size_t off_tet_count = 48;
constexpr std::size_t off_info = 56;  // 8 × binary64
constexpr std::size_t off_mesh_hash = 120;
constexpr std::size_t off_settings_hash = 128;
constexpr std::size_t off_treatment = 136;        // u8, Treatment
constexpr std::size_t off_selection = 137;        // u8, Selection
constexpr std::size_t off_reserved = 138;         // 6 zero bytes
constexpr std::size_t off_certified_lambda = 144; // binary64
constexpr std::size_t off_header_checksum = 152;

// Section table entry field offsets.
constexpr std::size_t ent_id = 0;
constexpr std::size_t ent_type = 4;
constexpr std::size_t ent_flags = 5;
constexpr std::size_t ent_reserved0 = 6;  // u16
constexpr std::size_t ent_count = 8;
constexpr std::size_t ent_offset = 16;
constexpr std::size_t ent_byte_size = 24;
constexpr std::size_t ent_checksum = 32;
constexpr std::size_t ent_reserved1 = 40;  // u64

constexpr std::uint8_t flag_optional = 1;

enum class ScalarType : std::uint8_t { f64 = 1, i32 = 2, u8 = 3 };

constexpr std::uint64_t scalar_bytes(ScalarType t) {
    switch (t) {
        case ScalarType::f64: return 8;
        case ScalarType::i32: return 4;
        case ScalarType::u8: return 1;
    }
    return 0;
}

template <class T> constexpr ScalarType scalar_type_of() {
    if constexpr (std::is_same_v<T, double>) return ScalarType::f64;
    else if constexpr (std::is_same_v<T, std::int32_t>) return ScalarType::i32;
    else {
        static_assert(std::is_same_v<T, std::uint8_t>);
        return ScalarType::u8;
    }
}

enum SectionId : std::uint32_t {
    sec_rest_positions = 1,
    sec_tets = 2,
    sec_node_mass = 3,
    sec_shape_class = 4,
    sec_omega2 = 5,
    sec_filtered_modes = 6,
    sec_constraint_kind = 7,
    sec_filtered = 8,
    sec_filtered_stiffness = 9,
    sec_edge_nodes = 10,
    sec_edge_rest = 11,
    sec_height_nodes = 12,
    sec_height_rest = 13,
    sec_volume_nodes = 14,
    sec_volume_rest = 15,
    sec_fixed = 16,
    sec_modal_element = 17,
    sec_modal_vectors = 18,
};
constexpr std::uint32_t section_id_count = 18;

struct SectionSpec {
    std::uint32_t id;
    const char* name;
    ScalarType type;
    bool required;
};

constexpr std::array<SectionSpec, section_id_count> section_specs = {{
    {sec_rest_positions, "rest_positions", ScalarType::f64, true},
    {sec_tets, "tets", ScalarType::i32, true},
    {sec_node_mass, "node_mass", ScalarType::f64, true},
    {sec_shape_class, "shape_class", ScalarType::u8, true},
    {sec_omega2, "omega2", ScalarType::f64, true},
    {sec_filtered_modes, "filtered_modes", ScalarType::u8, true},
    {sec_constraint_kind, "constraint_kind", ScalarType::u8, true},
    {sec_filtered, "filtered", ScalarType::i32, false},
    {sec_filtered_stiffness, "filtered_stiffness", ScalarType::f64, false},
    {sec_edge_nodes, "edge_nodes", ScalarType::i32, false},
    {sec_edge_rest, "edge_rest", ScalarType::f64, false},
    {sec_height_nodes, "height_nodes", ScalarType::i32, false},
    {sec_height_rest, "height_rest", ScalarType::f64, false},
    {sec_volume_nodes, "volume_nodes", ScalarType::i32, false},
    {sec_volume_rest, "volume_rest", ScalarType::f64, false},
    {sec_fixed, "fixed", ScalarType::u8, false},
    {sec_modal_element, "modal_element", ScalarType::i32, false},
    {sec_modal_vectors, "modal_vectors", ScalarType::f64, false},
}};

const SectionSpec* find_spec(std::uint32_t id) {
    return id >= 1 && id <= section_id_count ? &section_specs[id - 1] : nullptr;
}

/// The section id of a Model array's name (check_model() names the array); 0 for none.
std::uint32_t section_of(std::string_view array) {
    for (const SectionSpec& s : section_specs)
        if (array == s.name) return s.id;
    return 0;
}

const char* section_name(std::uint32_t id) {
    const SectionSpec* s = find_spec(id);
    return s ? s->name : "unknown";
}

/// Calls f(id, vector) for every array of the model, in section id order.
template <class M, class F> void visit_sections(M& m, F&& f) {
    f(sec_rest_positions, m.rest_positions);
    f(sec_tets, m.tets);
    f(sec_node_mass, m.node_mass);
    f(sec_shape_class, m.shape_class);
    f(sec_omega2, m.omega2);
    f(sec_filtered_modes, m.filtered_modes);
    f(sec_constraint_kind, m.constraint_kind);
    f(sec_filtered, m.filtered);
    f(sec_filtered_stiffness, m.filtered_stiffness);
    f(sec_edge_nodes, m.edge_nodes);
    f(sec_edge_rest, m.edge_rest);
    f(sec_height_nodes, m.height_nodes);
    f(sec_height_rest, m.height_rest);
    f(sec_volume_nodes, m.volume_nodes);
    f(sec_volume_rest, m.volume_rest);
    f(sec_fixed, m.fixed);
    f(sec_modal_element, m.modal_element);
    f(sec_modal_vectors, m.modal_vectors);
}

/// The bake settings of the header, in stored order.
std::array<double, 8> info_values(const BakeInfo& i) {
    return {i.material.young_modulus, i.material.poisson_ratio, i.material.density, i.dt,
            i.stability_radius,       i.safety,                 i.omega2_limit,     i.typical_edge};
}

void set_info_values(BakeInfo& i, const std::array<double, 8>& v) {
    i.material.young_modulus = v[0];
    i.material.poisson_ratio = v[1];
    i.material.density = v[2];
    i.dt = v[3];
    i.stability_radius = v[4];
    i.safety = v[5];
    i.omega2_limit = v[6];
    i.typical_edge = v[7];
}

// ---------------------------------------------------------------------------------------------
// Byte helpers (native byte order; the endianness marker records it).

template <class T> void put(std::byte* buf, std::size_t off, T v) { std::memcpy(buf + off, &v, sizeof(T)); }

template <class T> T get(const std::byte* buf, std::size_t off) {
    T v;
    std::memcpy(&v, buf + off, sizeof(T));
    return v;
}

constexpr std::uint64_t align_up(std::uint64_t x) { return (x + alignment - 1) / alignment * alignment; }

std::uint64_t xxh64(const void* data, std::size_t n) { return XXH64(data, n, 0); }

std::string hex(std::uint64_t v) {
    char buf[19];
    std::snprintf(buf, sizeof buf, "0x%016llx", static_cast<unsigned long long>(v));
    return buf;
}

// ---------------------------------------------------------------------------------------------
// Writer.

struct Piece {
    const std::byte* data;
    std::uint64_t offset;
    std::uint64_t size;
};

/// The header and section table of a model's file, and where each array goes.
struct Layout {
    std::vector<std::byte> head;  // header + section table
    std::vector<Piece> pieces;    // section data, ascending offsets
    std::uint64_t file_size = 0;
};

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
    throw Exception("cannot write cache " + path.string() + ": " + what);
}

Layout make_layout(const Model& m, const std::filesystem::path& path) {
    if (auto p = check_model(m)) {
        const std::uint32_t section = section_of(p->array);
        std::string where = section ? std::string("section '") + section_name(section) + "'" : "header";
        if (p->has_index) where += ", entry " + std::to_string(p->index);
        fail(path, "invalid model: " + where + ": " + p->what);
    }
    const std::uint64_t h = mesh_hash(m.rest_positions, m.tets);
    if (h != m.info.mesh_hash)
        fail(path, "info.mesh_hash " + hex(m.info.mesh_hash) + " is not mesh_hash(rest_positions, tets) = " + hex(h) +
                       " (set it with stab::mesh_hash)");

    Layout l;
    std::uint32_t count = 0;
    visit_sections(m, [&](std::uint32_t, const auto& v) { count += v.empty() ? 0u : 1u; });
    l.head.assign(header_size + count * entry_size, std::byte{0});
    std::byte* b = l.head.data();

    std::memcpy(b + off_magic, magic_bytes.data(), magic_bytes.size());
    put<std::uint32_t>(b, off_version, format_version);
    put<std::uint32_t>(b, off_endian, endian_marker);
    put<std::uint16_t>(b, off_scalar_size, scalar_size);
    put<std::uint16_t>(b, off_index_size, index_size);
    put<std::uint32_t>(b, off_header_size, static_cast<std::uint32_t>(header_size));
    put<std::uint32_t>(b, off_section_count, count);
    put<std::uint32_t>(b, off_entry_size, static_cast<std::uint32_t>(entry_size));
    put<std::uint64_t>(b, off_node_count, m.rest_positions.size() / 3);
    put<std::uint64_t>(b, off_tet_count, m.tets.size() / 4);
    const auto info = info_values(m.info);
    for (std::size_t i = 0; i < info.size(); ++i) put<double>(b, off_info + 8 * i, info[i]);
    put<std::uint64_t>(b, off_mesh_hash, m.info.mesh_hash);
    put<std::uint64_t>(b, off_settings_hash, m.info.settings_hash);
    put<std::uint8_t>(b, off_treatment, static_cast<std::uint8_t>(m.info.treatment));
    put<std::uint8_t>(b, off_selection, static_cast<std::uint8_t>(m.info.selection));
    put<double>(b, off_certified_lambda, m.info.certified_lambda);

    std::uint64_t end = l.head.size();
    std::size_t k = 0;
    visit_sections(m, [&](std::uint32_t id, const auto& v) {
        if (v.empty()) return;
        using T = typename std::decay_t<decltype(v)>::value_type;
        const std::uint64_t offset = align_up(end);
        const std::uint64_t bytes = v.size() * sizeof(T);
        std::byte* e = b + header_size + k * entry_size;
        put<std::uint32_t>(e, ent_id, id);
        put<std::uint8_t>(e, ent_type, static_cast<std::uint8_t>(scalar_type_of<T>()));
        put<std::uint64_t>(e, ent_count, v.size());
        put<std::uint64_t>(e, ent_offset, offset);
        put<std::uint64_t>(e, ent_byte_size, bytes);
        put<std::uint64_t>(e, ent_checksum, xxh64(v.data(), bytes));
        l.pieces.push_back({reinterpret_cast<const std::byte*>(v.data()), offset, bytes});
        end = offset + bytes;
        ++k;
    });
    l.file_size = end;
    put<std::uint64_t>(b, off_file_size, end);

    XXH64_state_t state;
    XXH64_reset(&state, 0);
    XXH64_update(&state, b, off_header_checksum);
    XXH64_update(&state, b + header_size, l.head.size() - header_size);
    put<std::uint64_t>(b, off_header_checksum, XXH64_digest(&state));
    return l;
}

std::string errno_text(int err) { return std::error_code(err, std::generic_category()).message(); }

/// A file descriptor closed, and a temporary file removed, unless the write was committed.
class TempFile {
public:
    TempFile(const std::filesystem::path& target) : m_target(target) {
        static std::atomic<unsigned> counter{0};
        const auto dir = target.parent_path().empty() ? std::filesystem::path(".") : target.parent_path();
        for (int attempt = 0; attempt < 100; ++attempt) {
            const auto stamp = static_cast<unsigned long long>(
                std::chrono::steady_clock::now().time_since_epoch().count());
            std::string name = target.filename().string();
            name.insert(name.begin(), '.');
            name += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1)) + "." +
                    std::to_string(stamp % 1000000007ull);
            m_path = dir / name;
            m_fd = ::open(m_path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
            if (m_fd >= 0) return;
            if (errno != EEXIST) break;
        }
        const int err = errno;
        m_path.clear();
        fail(target, "cannot create a temporary file in " + dir.string() + ": " + errno_text(err));
    }
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;
    ~TempFile() {
        if (m_fd >= 0) ::close(m_fd);
        if (!m_path.empty()) ::unlink(m_path.c_str());
    }

    void write_all(const std::byte* data, std::uint64_t size) {
        while (size > 0) {
            const std::size_t chunk = static_cast<std::size_t>(std::min<std::uint64_t>(size, 1u << 30));
            const ssize_t n = ::write(m_fd, data, chunk);
            if (n < 0) {
                if (errno == EINTR) continue;
                fail(m_target, "writing " + m_path.string() + ": " + errno_text(errno));
            }
            data += n;
            size -= static_cast<std::uint64_t>(n);
        }
    }

    void commit() {
        if (::fsync(m_fd) != 0) fail(m_target, "fsync of " + m_path.string() + ": " + errno_text(errno));
        const int fd = m_fd;
        m_fd = -1;
        if (::close(fd) != 0) fail(m_target, "closing " + m_path.string() + ": " + errno_text(errno));
        if (::rename(m_path.c_str(), m_target.c_str()) != 0)
            fail(m_target, "renaming " + m_path.string() + " to it: " + errno_text(errno));
        m_path.clear();
        // Make the rename itself durable; a failure here leaves a complete file, so it is not an error.
        const auto dir = m_target.parent_path().empty() ? std::filesystem::path(".") : m_target.parent_path();
        const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
        if (dfd >= 0) {
            ::fsync(dfd);
            ::close(dfd);
        }
    }

private:
    std::filesystem::path m_target;
    std::filesystem::path m_path;
    int m_fd = -1;
};

// ---------------------------------------------------------------------------------------------
// Loader.

/// Random access to the bytes of a cache.
class Source {
public:
    virtual ~Source() = default;
    virtual std::uint64_t size() const = 0;
    /// Reads `n` bytes at `offset` (inside size()); false on an I/O error.
    virtual bool read(std::uint64_t offset, void* dst, std::size_t n) = 0;
};

class SpanSource final : public Source {
public:
    explicit SpanSource(std::span<const std::byte> bytes) : m_bytes(bytes) {}
    std::uint64_t size() const override { return m_bytes.size(); }
    bool read(std::uint64_t offset, void* dst, std::size_t n) override {
        if (n) std::memcpy(dst, m_bytes.data() + offset, n);
        return true;
    }

private:
    std::span<const std::byte> m_bytes;
};

class FileSource final : public Source {
public:
    FileSource(std::FILE* f, std::uint64_t size) : m_file(f), m_size(size) {}
    std::uint64_t size() const override { return m_size; }
    bool read(std::uint64_t offset, void* dst, std::size_t n) override {
        if (offset != m_pos) {
            if (offset > static_cast<std::uint64_t>(std::numeric_limits<long>::max()) ||
                std::fseek(m_file, static_cast<long>(offset), SEEK_SET) != 0)
                return false;
            m_pos = offset;
        }
        const std::size_t got = n ? std::fread(dst, 1, n, m_file) : 0;
        m_pos += got;
        return got == n;
    }

private:
    std::FILE* m_file;
    std::uint64_t m_size;
    std::uint64_t m_pos = 0;
};

struct Entry {
    std::uint32_t id;
    std::uint8_t type;
    std::uint8_t flags;
    std::uint64_t count;
    std::uint64_t offset;
    std::uint64_t byte_size;
    std::uint64_t checksum;
};

class Loader {
public:
    Loader(Source& src, const ReadOptions& options, std::string_view name)
        : m_src(src), m_options(options), m_name(name) {}

    Result<Model> run() {
        Model model;
        if (!load(model)) return std::move(m_error);
        return model;
    }

private:
    bool refuse(ErrorCode code, const std::string& what) {
        m_error.code = code;
        m_error.message = std::string(m_name) + ": " + what;
        return false;
    }

    bool refuse_at(ErrorCode code, std::uint64_t offset, const std::string& what) {
        return refuse(code, "at byte " + std::to_string(offset) + ": " + what);
    }

    bool refuse_section(ErrorCode code, std::uint32_t id, std::uint64_t offset, const std::string& what) {
        return refuse(code, std::string("section '") + section_name(id) + "' (id " + std::to_string(id) +
                                  ") at byte " + std::to_string(offset) + ": " + what);
    }

    bool read_or_refuse(std::uint64_t offset, void* dst, std::size_t n) {
        if (m_src.read(offset, dst, n)) return true;
        return refuse_at(ErrorCode::io, offset, "read error");
    }

    bool load(Model& model) {
        const std::uint64_t size = m_src.size();
        std::array<std::byte, header_size> h{};
        const std::size_t have = static_cast<std::size_t>(std::min<std::uint64_t>(size, header_size));
        if (!read_or_refuse(0, h.data(), have)) return false;

        const std::size_t magic_have = std::min(have, magic_bytes.size());
        if (std::memcmp(h.data(), magic_bytes.data(), magic_have) != 0)
            return refuse(ErrorCode::bad_magic, "not a .stab cache (wrong magic bytes at byte 0)");
        if (have < off_endian + 4)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) +
                                                     " bytes is shorter than the " + std::to_string(header_size) +
                                                     "-byte header");
        const auto marker = get<std::uint32_t>(h.data(), off_endian);
        if (marker != endian_marker)
            return refuse_at(ErrorCode::bad_endianness, off_endian,
                             marker == endian_marker_swapped
                                 ? "written on a machine of the other byte order: re-run stab-prep on this one"
                                 : "unknown endianness marker " + hex(marker));
        const auto version = get<std::uint32_t>(h.data(), off_version);
        if (version != format_version)
            return refuse_at(ErrorCode::bad_version, off_version,
                             "format version " + std::to_string(version) + ", this loader reads version " +
                                 std::to_string(format_version) + ": re-run stab-prep to rebuild the cache");
        if (have < off_index_size + 2)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) +
                                                     " bytes is shorter than the header");
        const auto ss = get<std::uint16_t>(h.data(), off_scalar_size);
        const auto is = get<std::uint16_t>(h.data(), off_index_size);
        if (ss != scalar_size || is != index_size)
            return refuse_at(ErrorCode::bad_scalar_size, off_scalar_size,
                             "scalar size " + std::to_string(ss) + " and index size " + std::to_string(is) +
                                 ", this loader needs " + std::to_string(scalar_size) + " and " +
                                 std::to_string(index_size) + ": re-run stab-prep");
        if (have < header_size)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) +
                                                     " bytes is shorter than the " + std::to_string(header_size) +
                                                     "-byte header");

        const auto hs = get<std::uint32_t>(h.data(), off_header_size);
        const auto es = get<std::uint32_t>(h.data(), off_entry_size);
        const auto count = get<std::uint32_t>(h.data(), off_section_count);
        if (hs != header_size || es != entry_size)
            return refuse_at(ErrorCode::bad_section, off_header_size,
                             "header size " + std::to_string(hs) + " / table entry size " + std::to_string(es) +
                                 ", expected " + std::to_string(header_size) + " / " + std::to_string(entry_size));
        if (count > max_sections)
            return refuse_at(ErrorCode::bad_section, off_section_count,
                             std::to_string(count) + " sections, at most " + std::to_string(max_sections));
        const std::uint64_t table_end = header_size + std::uint64_t{count} * entry_size;
        if (table_end > size)
            return refuse(ErrorCode::truncated, "the section table (" + std::to_string(count) + " entries) ends at byte " +
                                                     std::to_string(table_end) + ", after the end of the file (" +
                                                     std::to_string(size) + " bytes)");
        std::vector<std::byte> table(static_cast<std::size_t>(table_end - header_size));
        if (!read_or_refuse(header_size, table.data(), table.size())) return false;

        XXH64_state_t state;
        XXH64_reset(&state, 0);
        XXH64_update(&state, h.data(), off_header_checksum);
        XXH64_update(&state, table.data(), table.size());
        const std::uint64_t header_sum = XXH64_digest(&state);
        const auto stored_sum = get<std::uint64_t>(h.data(), off_header_checksum);
        if (header_sum != stored_sum)
            return refuse_at(ErrorCode::bad_checksum, off_header_checksum,
                             "header checksum " + hex(stored_sum) + " does not match the header and section table (" +
                                 hex(header_sum) + "): the file is corrupted, re-run stab-prep");

        const auto file_size = get<std::uint64_t>(h.data(), off_file_size);
        if (size < file_size)
            return refuse(ErrorCode::truncated, "file of " + std::to_string(size) + " bytes, its header says " +
                                                     std::to_string(file_size));
        if (size > file_size)
            return refuse_at(ErrorCode::bad_section, file_size,
                             std::to_string(size - file_size) + " bytes after the end the header gives");
        for (std::size_t i = off_reserved; i < off_certified_lambda; ++i)
            if (h[i] != std::byte{0})
                return refuse_at(ErrorCode::bad_section, i, "reserved header byte is not zero");
        const auto treatment = get<std::uint8_t>(h.data(), off_treatment);
        if (treatment >= treatment_count)
            return refuse_at(ErrorCode::inconsistent, off_treatment,
                             "treatment code " + std::to_string(treatment) + " out of range [0, " +
                                 std::to_string(treatment_count) + ")");
        const auto selection = get<std::uint8_t>(h.data(), off_selection);
        if (selection >= selection_count)
            return refuse_at(ErrorCode::inconsistent, off_selection,
                             "selection code " + std::to_string(selection) + " out of range [0, " +
                                 std::to_string(selection_count) + ")");
        model.info.treatment = static_cast<Treatment>(treatment);
        model.info.selection = static_cast<FilterSelection>(selection);
        model.info.certified_lambda = get<double>(h.data(), off_certified_lambda);

        std::array<double, 8> info{};
        for (std::size_t i = 0; i < info.size(); ++i) info[i] = get<double>(h.data(), off_info + 8 * i);
        set_info_values(model.info, info);
        model.info.mesh_hash = get<std::uint64_t>(h.data(), off_mesh_hash);
        model.info.settings_hash = get<std::uint64_t>(h.data(), off_settings_hash);
        if (m_options.expected_mesh_hash != 0 && m_options.expected_mesh_hash != model.info.mesh_hash)
            return refuse_at(ErrorCode::mesh_mismatch, off_mesh_hash,
                             "baked from another mesh (mesh hash " + hex(model.info.mesh_hash) + ", expected " +
                                 hex(m_options.expected_mesh_hash) + "): re-run stab-prep on this mesh");
        if (m_options.expected_settings_hash != 0 && m_options.expected_settings_hash != model.info.settings_hash)
            return refuse_at(ErrorCode::settings_mismatch, off_settings_hash,
                             "baked with other settings (settings hash " + hex(model.info.settings_hash) +
                                 ", expected " + hex(m_options.expected_settings_hash) + "): re-run stab-prep");

        if (!parse_table(table, count, table_end, file_size)) return false;
        if (!read_sections(model, table_end)) return false;

        const auto node_count = get<std::uint64_t>(h.data(), off_node_count);
        const auto tet_count = get<std::uint64_t>(h.data(), off_tet_count);
        if (node_count != model.rest_positions.size() / 3 || model.rest_positions.size() % 3 != 0)
            return refuse_at(ErrorCode::inconsistent, off_node_count,
                             "header gives " + std::to_string(node_count) + " nodes, section 'rest_positions' has " +
                                 std::to_string(model.rest_positions.size()) + " values");
        if (tet_count != model.tets.size() / 4 || model.tets.size() % 4 != 0)
            return refuse_at(ErrorCode::inconsistent, off_tet_count,
                             "header gives " + std::to_string(tet_count) + " tets, section 'tets' has " +
                                 std::to_string(model.tets.size()) + " indices");

        if (auto p = check_model(model)) {
            const std::uint32_t section = section_of(p->array);
            if (section == 0) return refuse_at(ErrorCode::inconsistent, off_info, p->what);
            const Entry* e = entry_of(section);
            const std::uint64_t base = e ? e->offset : 0;
            const std::uint64_t at = base + (p->has_index ? p->index * scalar_bytes(static_cast<ScalarType>(e ? e->type : 1)) : 0);
            std::string what = p->what;
            if (p->has_index) what = "entry " + std::to_string(p->index) + ": " + what;
            return refuse_section(ErrorCode::inconsistent, section, at, what);
        }
        const std::uint64_t h_mesh = mesh_hash(model.rest_positions, model.tets);
        if (h_mesh != model.info.mesh_hash)
            return refuse_at(ErrorCode::inconsistent, off_mesh_hash,
                             "header mesh hash " + hex(model.info.mesh_hash) +
                                 " does not match the stored rest positions and tets (" + hex(h_mesh) + ")");
        return true;
    }

    const Entry* entry_of(std::uint32_t id) const {
        for (const Entry& e : m_entries)
            if (e.id == id) return &e;
        return nullptr;
    }

    bool parse_table(const std::vector<std::byte>& table, std::uint32_t count, std::uint64_t table_end,
                     std::uint64_t file_size) {
        m_entries.reserve(count);
        std::uint64_t end = table_end;
        std::uint32_t last_id = 0;
        for (std::uint32_t i = 0; i < count; ++i) {
            const std::byte* t = table.data() + std::size_t{i} * entry_size;
            const std::uint64_t at = header_size + std::uint64_t{i} * entry_size;
            Entry e{get<std::uint32_t>(t, ent_id),      get<std::uint8_t>(t, ent_type),
                    get<std::uint8_t>(t, ent_flags),    get<std::uint64_t>(t, ent_count),
                    get<std::uint64_t>(t, ent_offset),  get<std::uint64_t>(t, ent_byte_size),
                    get<std::uint64_t>(t, ent_checksum)};
            const std::string entry_text = "section table entry " + std::to_string(i) + " (id " + std::to_string(e.id) + ")";
            if (e.id <= last_id)
                return refuse_at(ErrorCode::bad_section, at + ent_id, entry_text + ": section ids not strictly ascending");
            last_id = e.id;
            if ((e.flags & ~flag_optional) != 0 || get<std::uint16_t>(t, ent_reserved0) != 0 ||
                get<std::uint64_t>(t, ent_reserved1) != 0)
                return refuse_at(ErrorCode::bad_section, at + ent_flags, entry_text + ": unknown flags or non-zero reserved bytes");
            const SectionSpec* spec = find_spec(e.id);
            if (!spec && !(e.flags & flag_optional))
                return refuse_at(ErrorCode::bad_section, at + ent_id,
                                 entry_text + ": unknown required section (written by a newer stab?): re-run stab-prep");
            const auto type = static_cast<ScalarType>(e.type);
            const std::uint64_t elem = scalar_bytes(type);
            if (elem == 0 || (spec && spec->type != type))
                return refuse_at(ErrorCode::bad_section, at + ent_type,
                                 entry_text + ": scalar type " + std::to_string(e.type) + " is wrong for this section");
            if (e.count == 0)
                return refuse_at(ErrorCode::bad_section, at + ent_count, entry_text + ": empty sections are left out, not stored");
            if (e.count > std::numeric_limits<std::uint64_t>::max() / elem || e.byte_size != e.count * elem)
                return refuse_at(ErrorCode::bad_section, at + ent_byte_size,
                                 entry_text + ": byte size " + std::to_string(e.byte_size) + " is not count " +
                                     std::to_string(e.count) + " × " + std::to_string(elem));
            if (e.offset != align_up(end))
                return refuse_at(ErrorCode::bad_section, at + ent_offset,
                                 entry_text + ": offset " + std::to_string(e.offset) + ", expected " +
                                     std::to_string(align_up(end)) + " (sections follow each other, " +
                                     std::to_string(alignment) + "-byte aligned)");
            if (e.offset > file_size || e.byte_size > file_size - e.offset)
                return refuse_at(ErrorCode::bad_section, at + ent_byte_size,
                                 entry_text + ": bytes " + std::to_string(e.offset) + " + " + std::to_string(e.byte_size) +
                                     " run past the end of the file (" + std::to_string(file_size) + " bytes)");
            end = e.offset + e.byte_size;
            m_entries.push_back(e);
        }
        if (end != file_size)
            return refuse_at(ErrorCode::bad_section, end,
                             std::to_string(file_size - end) + " bytes after the last section");
        for (const SectionSpec& s : section_specs)
            if (s.required && !entry_of(s.id))
                return refuse(ErrorCode::bad_section, std::string("required section '") + s.name + "' (id " +
                                                           std::to_string(s.id) + ") is missing");
        return true;
    }

    bool check_padding(std::uint64_t from, std::uint64_t to) {
        std::array<std::byte, alignment> pad{};
        const auto n = static_cast<std::size_t>(to - from);
        if (!read_or_refuse(from, pad.data(), n)) return false;
        for (std::size_t i = 0; i < n; ++i)
            if (pad[i] != std::byte{0}) return refuse_at(ErrorCode::bad_section, from + i, "padding byte is not zero");
        return true;
    }

    template <class T> bool read_section(const Entry& e, std::vector<T>& v) {
        if (e.count > std::numeric_limits<std::size_t>::max() / sizeof(T))
            return refuse_section(ErrorCode::bad_section, e.id, e.offset, "too large for this machine");
        v.resize(static_cast<std::size_t>(e.count));
        if (!read_or_refuse(e.offset, v.data(), static_cast<std::size_t>(e.byte_size))) return false;
        const std::uint64_t sum = xxh64(v.data(), static_cast<std::size_t>(e.byte_size));
        if (sum != e.checksum)
            return refuse_section(ErrorCode::bad_checksum, e.id, e.offset,
                                  std::to_string(e.byte_size) + " bytes, checksum " + hex(sum) + " where the table says " +
                                      hex(e.checksum) + ": the file is corrupted, re-run stab-prep");
        return true;
    }

    bool read_sections(Model& model, std::uint64_t table_end) {
        std::uint64_t end = table_end;
        for (const Entry& e : m_entries) {
            if (!check_padding(end, e.offset)) return false;
            bool ok = true;
            bool known = false;
            visit_sections(model, [&](std::uint32_t id, auto& v) {
                if (id != e.id || !ok) return;
                known = true;
                ok = read_section(e, v);
            });
            if (!ok) return false;
            if (!known) {  // an optional section of a newer writer: verified, then skipped
                // Read as bytes: its scalar type may be wider than one byte (count ≠ byte_size).
                Entry bytes = e;
                bytes.count = e.byte_size;
                std::vector<std::byte> skipped;
                if (!read_section(bytes, skipped)) return false;
            }
            end = e.offset + e.byte_size;
        }
        return true;
    }

    Source& m_src;
    const ReadOptions& m_options;
    std::string_view m_name;
    Error m_error;  ///< the first problem found
    std::vector<Entry> m_entries;
};

/// Runs a load, turning any exception (bad_alloc above all) into an Error.
template <class F> Result<Model> guarded(F&& f) noexcept {
    try {
        return f();
    } catch (const std::bad_alloc&) {
        Error e{ErrorCode::out_of_memory, {}};
        try {
            e.message = "out of memory while loading the cache";
        } catch (...) {
        }
        return e;
    } catch (...) {
        Error e{ErrorCode::io, {}};
        try {
            e.message = "unexpected failure while loading the cache";
        } catch (...) {
        }
        return e;
    }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

std::vector<std::byte> serialize(const Model& model) {
    const Layout l = make_layout(model, "<memory>");
    std::vector<std::byte> out(static_cast<std::size_t>(l.file_size), std::byte{0});
    std::memcpy(out.data(), l.head.data(), l.head.size());
    for (const Piece& p : l.pieces) std::memcpy(out.data() + p.offset, p.data, static_cast<std::size_t>(p.size));
    return out;
}

void write(const std::filesystem::path& path, const Model& model) {
    const Layout l = make_layout(model, path);
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec)) fail(path, "the path is a directory");

    TempFile tmp(path);
    tmp.write_all(l.head.data(), l.head.size());
    std::uint64_t end = l.head.size();
    const std::array<std::byte, alignment> zeros{};
    for (const Piece& p : l.pieces) {
        tmp.write_all(zeros.data(), p.offset - end);
        tmp.write_all(p.data, p.size);
        end = p.offset + p.size;
    }
    tmp.commit();
}

Result<Model> read(const std::filesystem::path& path, const ReadOptions& options) noexcept {
    return guarded([&]() -> Result<Model> {
        const std::string name = path.string();
        Error r{ErrorCode::io, {}};  // every refusal before the loader's is an I/O one
        std::error_code ec;
        const auto st = std::filesystem::status(path, ec);
        if (ec || !std::filesystem::exists(st)) {
            r.message = name + ": cannot open: " + (ec ? ec.message() : errno_text(ENOENT));
            return r;
        }
        if (std::filesystem::is_directory(st)) {
            r.message = name + ": cannot open: is a directory, not a .stab cache";
            return r;
        }
        if (!std::filesystem::is_regular_file(st)) {  // a FIFO or device could block or never end
            r.message = name + ": cannot open: not a regular file";
            return r;
        }
        std::FILE* f = std::fopen(path.c_str(), "rb");
        if (!f) {
            r.message = name + ": cannot open: " + errno_text(errno);
            return r;
        }
        struct Closer {
            std::FILE* f;
            ~Closer() { std::fclose(f); }
        } closer{f};
        long size = -1;
        if (std::fseek(f, 0, SEEK_END) == 0) size = std::ftell(f);
        if (size < 0 || std::fseek(f, 0, SEEK_SET) != 0) {
            r.message = name + ": cannot determine the file size: " + errno_text(errno);
            return r;
        }
        FileSource src(f, static_cast<std::uint64_t>(size));
        return Loader(src, options, name).run();
    });
}

Result<Model> read_bytes(std::span<const std::byte> bytes, const ReadOptions& options, std::string_view name) noexcept {
    return guarded([&]() -> Result<Model> {
        SpanSource src(bytes);
        return Loader(src, options, name).run();
    });
}

}  // namespace stab::cache
