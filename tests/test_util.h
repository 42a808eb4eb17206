// Helpers shared by the tests: per-test folders, files, expected errors.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "sprune/common.h"

namespace sprune::testing {

// This run's folder, removed when every test has run (test_util.cpp).
inline std::filesystem::path run_dir() {
    return std::filesystem::path(::testing::TempDir()) / ("sprune-tests-" + std::to_string(::getpid()));
}

// A fresh folder for the current test, inside the run's folder.
inline std::string test_dir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::filesystem::path dir = run_dir() / (std::string(info->test_suite_name()) + "." + info->name());
    std::filesystem::remove_all(dir);
    std::filesystem::create_directories(dir);
    return dir.string();
}

inline void write_file(const std::string& path, const std::string& bytes) {
    std::ofstream out(path, std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    ASSERT_TRUE(out.good());
}

// Runs f, expects sprune::error, and returns its message.
template <class F>
std::string error_message(F&& f) {
    try {
        f();
    } catch (const sprune::error& e) {
        return e.what();
    } catch (const std::exception& e) {
        ADD_FAILURE() << "threw a non-sprune exception: " << e.what();
        return {};
    }
    ADD_FAILURE() << "did not throw";
    return {};
}

}  // namespace sprune::testing
