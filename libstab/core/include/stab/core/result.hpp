// SPDX-License-Identifier: MIT
#pragma once
/// The result vocabulary of every call that reports a failure instead of throwing: the cache's
/// loader (stab::cache::read) and the runtime's API (stab::runtime). A Result<T> holds a value
/// or an Error: a code and a message a user can act on, naming the file, setting or element.
///
/// Why here: the loader and the runtime both link stab::core and nothing else in common, so
/// one vocabulary here costs neither a dependency. Why not exceptions: the runtime's API is
/// noexcept (it runs inside an embedding program, which may build without them), and the loader
/// runs at that program's start-up. The offline code throws stab::Exception (error.hpp) instead;
/// the two are different things and have different names.

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

namespace stab {

/// Why a call failed. The values are not stored anywhere and may be extended.
enum class ErrorCode : std::uint8_t {
    // What the runtime returns (stab::runtime): a cache refused by its loader is corrupt_cache
    // there, whatever the loader's own code below said; io and out_of_memory pass through.
    io = 1,         ///< the file is missing, a directory, or unreadable
    corrupt_cache,  ///< the cache was refused by its loader (magic, version, checksum, truncation, mismatch)
    invalid_model,  ///< the model's arrays disagree (sizes, indices, non-positive masses)
    invalid_scene,  ///< a scene setting is out of range (named in the message)
    unstable_step,  ///< Δt breaks the model's stability certificate and the scene does not force it
    solver,         ///< CHOLMOD could not analyse the constraint system
    out_of_memory,  ///< an allocation failed
    // What the cache's loader returns besides io and out_of_memory (stab::cache::read): which
    // check of the file failed.
    bad_magic,          ///< not a `.stab` file
    bad_version,        ///< written by another format version: re-run stab-prep
    bad_endianness,     ///< written on a machine of the other byte order: re-run stab-prep here
    bad_scalar_size,    ///< written with another size of double or index type
    truncated,          ///< the file is shorter than its header says (or than a header)
    bad_checksum,       ///< the header or a section does not match its xxh64 checksum
    bad_section,        ///< a malformed section table: unknown id, wrong type, bad offset or size
    mesh_mismatch,      ///< the cache was baked from another mesh than the caller expects
    settings_mismatch,  ///< the cache was baked with other settings than the caller expects
    inconsistent,       ///< sections disagree (counts, index or code out of range, non-finite value)
};

/// Name of an error code ("corrupt_cache"), for messages and logs.
constexpr std::string_view error_code_name(ErrorCode c) noexcept {
    switch (c) {
        case ErrorCode::io:
            return "io";
        case ErrorCode::corrupt_cache:
            return "corrupt_cache";
        case ErrorCode::invalid_model:
            return "invalid_model";
        case ErrorCode::invalid_scene:
            return "invalid_scene";
        case ErrorCode::unstable_step:
            return "unstable_step";
        case ErrorCode::solver:
            return "solver";
        case ErrorCode::out_of_memory:
            return "out_of_memory";
        case ErrorCode::bad_magic:
            return "bad_magic";
        case ErrorCode::bad_version:
            return "bad_version";
        case ErrorCode::bad_endianness:
            return "bad_endianness";
        case ErrorCode::bad_scalar_size:
            return "bad_scalar_size";
        case ErrorCode::truncated:
            return "truncated";
        case ErrorCode::bad_checksum:
            return "bad_checksum";
        case ErrorCode::bad_section:
            return "bad_section";
        case ErrorCode::mesh_mismatch:
            return "mesh_mismatch";
        case ErrorCode::settings_mismatch:
            return "settings_mismatch";
        case ErrorCode::inconsistent:
            return "inconsistent";
    }
    return "unknown";
}

/// A failure: what kind, and a message naming the file, setting or element concerned.
struct Error {
    ErrorCode code = ErrorCode::invalid_model;
    std::string message;
};

namespace detail {
/// A Result read the wrong way (value() of an error, error() of a value) is a bug in the caller,
/// not a run-time condition: the callers are noexcept, so it cannot throw, and carrying on would
/// read memory that holds no T. It says what was read and why on stderr, then aborts (a gtest
/// death test can watch it: tests/core/test_result.cpp).
[[noreturn]] inline void bad_result_access(const char* what, const Error* error) noexcept {
    if (error)
        std::fprintf(stderr, "stab: %s of a failed Result (%.*s: %s)\n", what,
                     static_cast<int>(error_code_name(error->code).size()),
                     error_code_name(error->code).data(), error->message.c_str());
    else
        std::fprintf(stderr, "stab: %s of a Result that holds a value\n", what);
    std::abort();
}
}  // namespace detail

/// Either a value of type T or an Error. Check ok() before value(): value() of an error (and
/// error() of a value) prints what was read on stderr and aborts (detail::bad_result_access).
template <class T>
class [[nodiscard]] Result {
public:
    Result(T value) noexcept(std::is_nothrow_move_constructible_v<T>) : m_state(std::move(value)) {}
    Result(Error error) noexcept : m_state(std::move(error)) {}

    /// True when a value is held.
    bool ok() const noexcept { return m_state.index() == 0; }
    explicit operator bool() const noexcept { return ok(); }

    /// The value; only when ok(), else aborts.
    T& value() & noexcept { return *checked_value(); }
    const T& value() const& noexcept { return *checked_value(); }
    T&& value() && noexcept { return std::move(*checked_value()); }

    /// The error; only when !ok(), else aborts.
    const Error& error() const noexcept {
        const Error* e = std::get_if<1>(&m_state);
        if (!e)
            detail::bad_result_access("error()", nullptr);
        return *e;
    }

private:
    T* checked_value() const noexcept {
        const T* v = std::get_if<0>(&m_state);
        if (!v)
            detail::bad_result_access("value()", std::get_if<1>(&m_state));
        return const_cast<T*>(v);
    }

    std::variant<T, Error> m_state;
};

}  // namespace stab
