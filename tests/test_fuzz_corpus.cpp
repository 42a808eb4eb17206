// The fuzzers' seed corpora (fuzz/corpus/<target>/) replayed through the
// readers in the ordinary suite: every file named "nasty-*" must be refused
// with sprune::error, every other file must be read. A fuzzer's finding is
// kept here as "found-*" (read) or "nasty-found-*" (refused); its regression
// test is in test_fuzz_findings.cpp. .sprune files whose header checksum is zero
// are resealed first, as the fuzzer does.
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <vector>

#include "../fuzz/sprune_reseal.h"
#include "sprune/file.h"
#include "sprune/mesh.h"
#include "sprune/render/sequence.h"
#include "test_util.h"

namespace sprune {
namespace {

namespace fs = std::filesystem;

std::vector<uint8_t> read_bytes(const fs::path& path) {
    std::ifstream in(path, std::ios::binary);
    return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::vector<fs::path> corpus(const std::string& target) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(fs::path(SPRUNE_SOURCE_DIR) / "fuzz" / "corpus" / target))
        if (entry.is_regular_file()) files.push_back(entry.path());
    std::sort(files.begin(), files.end());
    return files;
}

bool must_be_refused(const fs::path& file) {
    const std::string name = file.filename().string();
    return name.rfind("nasty-", 0) == 0;
}

// Copies each corpus file into the test's folder (resealed if asked) and reads it.
template <class Read>
void replay(const std::string& target, const std::string& extension, Read read) {
    const std::string dir = testing::test_dir();
    testing::write_file(dir + "/plant.sprune", "");  // the scenes' objects
    const std::vector<fs::path> files = corpus(target);
    ASSERT_GE(files.size(), 4u) << target;
    size_t refused = 0;
    for (const fs::path& file : files) {
        std::vector<uint8_t> bytes = read_bytes(file);
        if (target == "sprune") fuzz::reseal_if_asked(bytes);
        const std::string path = dir + "/input" + extension;
        testing::write_file(path, std::string(bytes.begin(), bytes.end()));
        if (must_be_refused(file)) {
            EXPECT_FALSE(testing::error_message([&] { read(path); }).empty()) << file;
            ++refused;
        } else {
            EXPECT_NO_THROW(read(path)) << file;
        }
    }
    EXPECT_GE(refused, 1u) << target << ": no nasty file in the corpus";
    EXPECT_LT(refused, files.size()) << target << ": no valid file in the corpus";
}

TEST(FuzzCorpus, Sprune) {
    replay("sprune", ".sprune", [](const std::string& path) { read_sprune(path); });
}
TEST(FuzzCorpus, Ply) {
    replay("ply", ".ply", [](const std::string& path) { read_ply(path); });
}
TEST(FuzzCorpus, Obj) {
    replay("obj", ".obj", [](const std::string& path) { read_obj(path); });
}
TEST(FuzzCorpus, Gltf) {
    replay("gltf", ".glb", [](const std::string& path) { read_gltf(path); });
}
TEST(FuzzCorpus, Scene) {
    replay("scene", ".json", [](const std::string& path) { read_sequence_json(path); });
}

}  // namespace
}  // namespace sprune
