#pragma once
/// Fallible calls of the runtime return a Result<T>: a value, or an Error with a code and a
/// message a user can act on. Nothing in the runtime's API throws (after Jolt's Result<T>).

#include <cstdint>
#include <cstdio>
#include <cstdlib>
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

namespace detail {
/// A Result read the wrong way (value() of an error, error() of a value) is a bug in the caller,
/// not a run-time condition: the API is noexcept, so it cannot throw, and carrying on would read
/// memory that holds no T. It says what was read and why on stderr, then aborts.
[[noreturn]] inline void bad_result_access(const char* what, const Error* error) noexcept {
    if (error)
        std::fprintf(stderr, "stab::runtime: %s of a failed Result (%.*s: %s)\n", what,
                     static_cast<int>(error_code_name(error->code).size()), error_code_name(error->code).data(),
                     error->message.c_str());
    else
        std::fprintf(stderr, "stab::runtime: %s of a Result that holds a value\n", what);
    std::abort();
}
}  // namespace detail

/// Either a value of type T or an Error. Check ok() before value(): value() of an error (and
/// error() of a value) aborts with a message on stderr (detail::bad_result_access).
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
        if (!e) detail::bad_result_access("error()", nullptr);
        return *e;
    }

private:
    T* checked_value() const noexcept {
        const T* v = std::get_if<0>(&m_state);
        if (!v) detail::bad_result_access("value()", std::get_if<1>(&m_state));
        return const_cast<T*>(v);
    }

    std::variant<T, Error> m_state;
};

}  // namespace stab::runtime
