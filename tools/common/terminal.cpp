// SPDX-License-Identifier: MIT
#include "terminal.hpp"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <mutex>
#include <string>

namespace stab::tools {

bool stderr_is_terminal() { return ::isatty(STDERR_FILENO) == 1; }

void install_stderr_log(std::string_view tool, bool verbose) {
    set_log_sink([name = std::string(tool), verbose](LogLevel level, std::string_view message) {
        static std::mutex mutex;
        if (level == LogLevel::debug && !verbose)
            return;
        const char* tag = level == LogLevel::error     ? "error: "
                          : level == LogLevel::warning ? "warning: "
                                                       : "";
        std::lock_guard lock(mutex);
        std::cerr << name << ": " << tag << message << '\n';
    });
}

ProgressBar::ProgressBar(std::string label, std::chrono::milliseconds delay)
    : m_label(std::move(label)),
      m_start(std::chrono::steady_clock::now()),
      m_delay(delay),
      m_enabled(stderr_is_terminal()) {}

ProgressBar::~ProgressBar() { done(); }

void ProgressBar::update(std::size_t done_count, std::size_t total) {
    if (!m_enabled || total == 0)
        return;
    const auto now = std::chrono::steady_clock::now();
    if (now - m_start < m_delay)
        return;
    if (m_drawn && now - m_last_draw < std::chrono::milliseconds(100) && done_count < total)
        return;
    m_last_draw = now;
    m_drawn = true;
    constexpr int width = 40;
    const double f = static_cast<double>(done_count) / static_cast<double>(total);
    const int filled = static_cast<int>(f * width);
    std::string bar(static_cast<std::size_t>(filled), '#');
    bar.resize(width, '.');
    std::fprintf(stderr, "\r%s [%s] %3d%%", m_label.c_str(), bar.c_str(), static_cast<int>(f * 100));
    std::fflush(stderr);
}

void ProgressBar::done() {
    if (m_drawn) {
        std::fprintf(stderr, "\r\033[K");
        std::fflush(stderr);
        m_drawn = false;
    }
    m_enabled = false;
}

ProgressSink ProgressBar::sink() {
    return [this](std::size_t d, std::size_t t) { update(d, t); };
}

int guarded_main(const char* tool, int (*body)(int, char**), int argc, char** argv) noexcept {
    try {
        try {
            return body(argc, argv);
        } catch (const UsageError& e) {
            std::cerr << tool << ": error: " << e.what() << '\n';
            return exit_usage;
        } catch (const std::bad_alloc&) {
            std::cerr << tool << ": error: out of memory\n";
            return exit_failure;
        } catch (const std::exception& e) {
            std::cerr << tool << ": error: " << e.what() << '\n';
            return exit_failure;
        }
    } catch (...) {  // writing the message itself failed
        return exit_failure;
    }
}

}  // namespace stab::tools
