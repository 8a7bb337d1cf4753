// SPDX-License-Identifier: MIT
#pragma once
// Running the tools from tests: exit status, stdout and stderr, in a fresh folder per test.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace stab::test {

struct ToolRun {
    int status = -1;  ///< exit status, -1 when killed by a signal
    std::string out, err;
};

/// Runs `exe args` through the shell with stdin closed; captures stdout and stderr.
inline ToolRun run_tool(const std::string& exe, const std::string& args) {
    static int counter = 0;
    const auto err_file =
        std::filesystem::temp_directory_path() /
        ("stab_test_tool_err_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    const std::string cmd = "'" + exe + "' " + args + " </dev/null 2>'" + err_file.string() + "'";
    ToolRun r;
    FILE* p = ::popen(cmd.c_str(), "r");
    if (!p)
        return r;
    std::array<char, 4096> buf{};
    std::size_t n;
    while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0)
        r.out.append(buf.data(), n);
    const int st = ::pclose(p);
    r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    std::ifstream e(err_file);
    std::stringstream ss;
    ss << e.rdbuf();
    r.err = ss.str();
    std::filesystem::remove(err_file);
    return r;
}

/// A test with its own empty temporary folder, removed afterwards.
class TempDirTest : public ::testing::Test {
protected:
    void SetUp() override {
        m_dir = std::filesystem::temp_directory_path() /
                ("stab_test_" + std::to_string(::getpid()) + "_" +
                 ::testing::UnitTest::GetInstance()->current_test_info()->test_suite_name() + "_" +
                 ::testing::UnitTest::GetInstance()->current_test_info()->name());
        std::filesystem::remove_all(m_dir);
        std::filesystem::create_directories(m_dir);
    }
    void TearDown() override { std::filesystem::remove_all(m_dir); }
    const std::filesystem::path& dir() const { return m_dir; }

private:
    std::filesystem::path m_dir;
};

}  // namespace stab::test
