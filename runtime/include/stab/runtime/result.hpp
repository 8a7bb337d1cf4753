#pragma once
/// Fallible calls of the runtime return a Result<T>: a value, or an Error with a code and a
/// message a user can act on. Nothing in the runtime's API throws (after Jolt's Result<T>).

#include <cstdint>
#include <new>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <variant>

namespace stab::runtime {

/// Why a runtime call failed.
enum class ErrorCode : std::uint8_t {
    io = 1,          ///< the cache file is missing or unreadable
    corrupt_cache,   ///< the cache was refused by its loader (magic, version, checksum, truncation, mismatch)
    invalid_model,   ///< the model's arrays disagree (sizes, indices, non-positive masses)
    invalid_scene,   ///< a scene setting is out of range (named in the message)
    unstable_step,   ///< Δt breaks the model's stability certificate and the scene does not force it
    solver,          ///< CHOLMOD could not analyse the constraint system
    out_of_memory,   ///< an allocation failed
};

/// Name of an error code ("corrupt_cache").
constexpr std::string_view error_code_name(ErrorCode c) noexcept {
    switch (c) {
        case ErrorCode::io: return "io";
        case ErrorCode::corrupt_cache: return "corrupt_cache";
        case ErrorCode::invalid_model: return "invalid_model";
        case ErrorCode::invalid_scene: return "invalid_scene";
        case ErrorCode::unstable_step: return "unstable_step";
        case ErrorCode::solver: return "solver";
        case ErrorCode::out_of_memory: return "out_of_memory";
    }
    return "unknown";
}

/// A failure: what kind, and a message naming the file, setting or element concerned.
struct Error {
    ErrorCode code = ErrorCode::invalid_model;
    std::string message;
};

/// Either a value of type T or an Error. Check ok() before value().
template <class T>
class [[nodiscard]] Result {
public:
    Result(T value) noexcept(std::is_nothrow_move_constructible_v<T>) : m_state(std::move(value)) {}
    Result(Error error) noexcept : m_state(std::move(error)) {}

    /// True when a value is held.
    bool ok() const noexcept { return m_state.index() == 0; }
    explicit operator bool() const noexcept { return ok(); }

    /// The value; only when ok().
    T& value() & noexcept { return *std::get_if<0>(&m_state); }
    const T& value() const& noexcept { return *std::get_if<0>(&m_state); }
    T&& value() && noexcept { return std::move(*std::get_if<0>(&m_state)); }

    /// The error; only when !ok().
    const Error& error() const noexcept { return *std::get_if<1>(&m_state); }

private:
    std::variant<T, Error> m_state;
};

}  // namespace stab::runtime
