#include "test_util.h"

namespace {
// Removes the run's folder once every test has run.
struct remove_run_dir : ::testing::Environment {
    void TearDown() override {
        std::error_code ignored;
        std::filesystem::remove_all(sprune::testing::run_dir(), ignored);
    }
};
[[maybe_unused]] ::testing::Environment* const cleanup =
    ::testing::AddGlobalTestEnvironment(new remove_run_dir);
}  // namespace
