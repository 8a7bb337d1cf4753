// SPDX-License-Identifier: MIT
/// The `.stab` writer. Layout: layout.hpp and docs/cache-format.md.
///
/// Why the writer checks the model first (stab::check_model, the loader's own rules): so that it
/// never produces a file the loader refuses. Why a temporary file, fsync and rename: an existing
/// cache is replaced whole or not at all, so a crash never leaves a half-written one behind.

#include "stab/cache/cache.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <string>
#include <system_error>
#include <type_traits>
#include <vector>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "layout.hpp"
#include "stab/core/error.hpp"

namespace stab::cache {
namespace {

using namespace detail;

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
        if (p->has_index)
            where += ", entry " + std::to_string(p->index);
        fail(path, "invalid model: " + where + ": " + p->what);
    }
    const std::uint64_t h = mesh_hash(m.rest_positions, m.tets);
    if (h != m.info.mesh_hash)
        fail(path, "info.mesh_hash " + hex(m.info.mesh_hash) + " is not mesh_hash(rest_positions, tets) = " +
                       hex(h) + " (set it with stab::mesh_hash)");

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
    for (std::size_t i = 0; i < info.size(); ++i)
        put<double>(b, off_info + 8 * i, info[i]);
    put<std::uint64_t>(b, off_mesh_hash, m.info.mesh_hash);
    put<std::uint64_t>(b, off_settings_hash, m.info.settings_hash);
    put<std::uint8_t>(b, off_treatment, static_cast<std::uint8_t>(m.info.treatment));
    put<std::uint8_t>(b, off_selection, static_cast<std::uint8_t>(m.info.selection));
    put<double>(b, off_certified_lambda, m.info.certified_lambda);

    std::uint64_t end = l.head.size();
    std::size_t k = 0;
    visit_sections(m, [&](std::uint32_t id, const auto& v) {
        if (v.empty())
            return;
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

/// A file descriptor closed, and a temporary file removed, unless the write was committed.
class TempFile {
public:
    TempFile(const std::filesystem::path& target) : m_target(target) {
        static std::atomic<unsigned> counter{0};
        const auto dir = target.parent_path().empty() ? std::filesystem::path(".") : target.parent_path();
        for (int attempt = 0; attempt < 100; ++attempt) {
            const auto stamp =
                static_cast<unsigned long long>(std::chrono::steady_clock::now().time_since_epoch().count());
            std::string name = target.filename().string();
            name.insert(name.begin(), '.');
            name += ".tmp." + std::to_string(::getpid()) + "." + std::to_string(counter.fetch_add(1)) + "." +
                    std::to_string(stamp % 1000000007ull);
            m_path = dir / name;
            m_fd = ::open(m_path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
            if (m_fd >= 0)
                return;
            if (errno != EEXIST)
                break;
        }
        const int err = errno;
        m_path.clear();
        fail(target, "cannot create a temporary file in " + dir.string() + ": " + errno_text(err));
    }
    TempFile(const TempFile&) = delete;
    TempFile& operator=(const TempFile&) = delete;
    ~TempFile() {
        if (m_fd >= 0)
            ::close(m_fd);
        if (!m_path.empty())
            ::unlink(m_path.c_str());
    }

    void write_all(const std::byte* data, std::uint64_t size) {
        while (size > 0) {
            const std::size_t chunk = static_cast<std::size_t>(std::min<std::uint64_t>(size, 1u << 30));
            const ssize_t n = ::write(m_fd, data, chunk);
            if (n < 0) {
                if (errno == EINTR)
                    continue;
                fail(m_target, "writing " + m_path.string() + ": " + errno_text(errno));
            }
            data += n;
            size -= static_cast<std::uint64_t>(n);
        }
    }

    void commit() {
        if (::fsync(m_fd) != 0)
            fail(m_target, "fsync of " + m_path.string() + ": " + errno_text(errno));
        const int fd = m_fd;
        m_fd = -1;
        if (::close(fd) != 0)
            fail(m_target, "closing " + m_path.string() + ": " + errno_text(errno));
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
}  // namespace

std::vector<std::byte> serialize(const Model& model) {
    const Layout l = make_layout(model, "<memory>");
    std::vector<std::byte> out(static_cast<std::size_t>(l.file_size), std::byte{0});
    std::memcpy(out.data(), l.head.data(), l.head.size());
    for (const Piece& p : l.pieces)
        std::memcpy(out.data() + p.offset, p.data, static_cast<std::size_t>(p.size));
    return out;
}

void write(const std::filesystem::path& path, const Model& model) {
    const Layout l = make_layout(model, path);
    std::error_code ec;
    if (std::filesystem::is_directory(path, ec))
        fail(path, "the path is a directory");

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

}  // namespace stab::cache
