// The direction of the libraries' dependencies, read from the sources'
// #include lines: core <- render <- lab. The core (src/core, src/io,
// src/scene and the headers directly under include/sprune/) includes neither
// the renderer's nor the lab's headers, nor Embree, TBB or OpenImageIO; the
// renderer (src/render, src/metrics, include/sprune/render/) includes no lab
// header. The link side of the same rule is CMake's: sprune_render does not
// link sprune_lab, and sprune_render_alone (tests/layout/) links every object
// of sprune_render without the lab.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "cli_util.h"

namespace {

namespace fs = std::filesystem;
using sprune::testing::slurp;
using sprune::testing::split;

const fs::path source_dir = SPRUNE_SOURCE_DIR;

// The names a text #includes, "x" and <x> alike, in order.
std::vector<std::string> included_names(const std::string& text) {
    static const std::regex include_line(R"(^\s*#\s*include\s*["<]([^">]+)[">])");
    std::vector<std::string> names;
    std::smatch match;
    for (const std::string& line : split(text, '\n'))
        if (std::regex_search(line, match, include_line)) names.push_back(match[1]);
    return names;
}

// The C++ files directly in a folder of the source tree.
std::vector<fs::path> sources_in(const std::string& folder) {
    std::vector<fs::path> files;
    for (const auto& entry : fs::directory_iterator(source_dir / folder)) {
        const std::string ext = entry.path().extension().string();
        if (entry.is_regular_file() && (ext == ".cpp" || ext == ".h")) files.push_back(entry.path());
    }
    return files;
}

// The lab's headers: the public ones (sprune/lab/...) and the internal ones
// of src/lab, which a file elsewhere could reach by their bare names or by a
// relative path.
bool is_lab_header(const std::string& name) {
    static const std::set<std::string> internal = [] {
        std::set<std::string> names;
        for (const fs::path& file : sources_in("src/lab"))
            if (file.extension() == ".h") names.insert(file.filename().string());
        return names;
    }();
    if (name.rfind("sprune/lab/", 0) == 0 || name.find("lab/") != std::string::npos) return true;
    return internal.count(fs::path(name).filename().string()) > 0;
}

bool is_render_header(const std::string& name) {
    return name.rfind("sprune/render/", 0) == 0 || name.find("render/") != std::string::npos ||
           name.rfind("embree", 0) == 0 || name.rfind("tbb/", 0) == 0 ||
           name.rfind("OpenImageIO/", 0) == 0;
}

// "file: #include name" for every include in folders that breaks the rule.
template <class Forbidden>
std::vector<std::string> violations(const std::vector<std::string>& folders, Forbidden forbidden,
                                    size_t& files_read) {
    std::vector<std::string> found;
    for (const std::string& folder : folders)
        for (const fs::path& file : sources_in(folder)) {
            ++files_read;
            for (const std::string& name : included_names(slurp(file.string())))
                if (forbidden(name))
                    found.push_back(fs::relative(file, source_dir).string() + ": #include " + name);
        }
    return found;
}

}  // namespace

// The rule's reading of an include line, on the lines it must refuse and
// those it must let through.
TEST(Layout, TheRuleRecognisesLabAndRenderHeaders) {
    EXPECT_EQ(included_names("#include \"sprune/lab/figure2.h\"\n  # include <embree3/rtcore.h>\n"),
              (std::vector<std::string>{"sprune/lab/figure2.h", "embree3/rtcore.h"}));
    EXPECT_TRUE(is_lab_header("sprune/lab/figure2.h"));
    EXPECT_TRUE(is_lab_header("external_tool.h"));  // src/lab's internal header, by its bare name
    EXPECT_TRUE(is_lab_header("../lab/child_process.h"));
    EXPECT_FALSE(is_lab_header("sprune/render/render.h"));
    EXPECT_FALSE(is_lab_header("render_detail.h"));
    EXPECT_TRUE(is_render_header("sprune/render/image.h"));
    EXPECT_TRUE(is_render_header("OpenImageIO/imageio.h"));
    EXPECT_FALSE(is_render_header("sprune/pipeline.h"));
}

TEST(Layout, TheRendererIncludesNoLabHeader) {
    size_t files_read = 0;
    const std::vector<std::string> found =
        violations({"src/render", "src/metrics", "include/sprune/render"}, is_lab_header, files_read);
    EXPECT_GT(files_read, 20u);  // the folders are where this test looks
    EXPECT_TRUE(found.empty()) << "the renderer depends on the lab:\n" << ::testing::PrintToString(found);
}

TEST(Layout, TheCoreIncludesNeitherRendererNorLab) {
    size_t files_read = 0;
    const std::vector<std::string> found = violations(
        {"src/core", "src/io", "src/scene", "include/sprune"},
        [](const std::string& name) { return is_render_header(name) || is_lab_header(name); }, files_read);
    EXPECT_GT(files_read, 20u);
    EXPECT_TRUE(found.empty()) << "the core depends on the renderer or the lab:\n"
                               << ::testing::PrintToString(found);
}
