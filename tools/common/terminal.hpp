// SPDX-License-Identifier: MIT
#pragma once
/// What every stab tool shares on the terminal: messages on stderr, a progress bar that only a
/// terminal sees, and the mapping of failures to exit codes.

#include <chrono>
#include <cstddef>
#include <functional>
#include <string>
#include <string_view>

#include "stab/core/error.hpp"
#include "stab/core/log.hpp"

namespace stab::tools {

/// Exit codes of every tool (documented in docs/tools.md).
enum Exit : int {
    exit_ok = 0,
    exit_failure = 1,  ///< bad input, a refused cache, a failed write, a diverged run
    exit_usage = 2,    ///< bad command line or scene option
};

/// A bad command line or scene option: the tools exit with exit_usage.
struct UsageError : Exception {
    using Exception::Exception;
};

/// Connect stab's log sink to stderr ("stab-prep: warning: ..."). `verbose` shows debug lines.
void install_stderr_log(std::string_view tool, bool verbose);

/// A progress bar on stderr, drawn only when stderr is a terminal and the work has already
/// lasted `delay`; it draws at most every 100 ms and clears itself on done() or destruction.
/// Thread-safe: the bake calls it from worker threads (under its own lock).
class ProgressBar {
public:
    explicit ProgressBar(std::string label,
                         std::chrono::milliseconds delay = std::chrono::milliseconds(1000));
    ~ProgressBar();
    ProgressBar(const ProgressBar&) = delete;
    ProgressBar& operator=(const ProgressBar&) = delete;

    void update(std::size_t done, std::size_t total);
    void done();
    /// A sink that forwards to update().
    ProgressSink sink();

private:
    std::string m_label;
    std::chrono::steady_clock::time_point m_start;
    std::chrono::steady_clock::time_point m_last_draw{};
    std::chrono::milliseconds m_delay;
    bool m_enabled = false;
    bool m_drawn = false;
};

/// True when stderr is a terminal.
bool stderr_is_terminal();

/// A tool's main: runs `body(argc, argv)` and maps what escapes it to a message on stderr
/// ("<tool>: error: ...") and an exit code (UsageError: exit_usage; anything else: exit_failure).
int guarded_main(const char* tool, int (*body)(int, char**), int argc, char** argv) noexcept;

}  // namespace stab::tools
