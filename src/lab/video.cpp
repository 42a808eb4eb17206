// sprune video: a folder of rendered frames assembled into a movie by ffmpeg.
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "external_tool.h"
#include "report_format.h"
#include "sprune/render/image.h"
#include "sprune/text_file.h"
#include "sprune/lab/video.h"
#include "sprune/render/sequence.h"

namespace sprune {

namespace fs = std::filesystem;

namespace {

// A new folder of this process's own under the system's temporary folder
// (mkdtemp: a name no one can have planted), removed with what is in it
// when the scope ends.
struct scratch_folder {
    fs::path path;
    explicit scratch_folder(const std::string& prefix) {
        std::error_code ec;
        const fs::path system = fs::temp_directory_path(ec);
        if (ec) throw error("no temporary folder for the video's frames: " + ec.message());
        std::string name = (system / (prefix + ".XXXXXX")).string();
        if (::mkdtemp(name.data()) == nullptr)
            throw error(name + ": cannot create a temporary folder: " + std::strerror(errno ? errno : EIO));
        path = name;
        cleanup.cover(name, true);
    }
    ~scratch_folder() {
        cleanup.release();
        std::error_code ec;
        fs::remove_all(path, ec);
    }
    interrupt_cleanup cleanup;  // removes the folder if the run is interrupted
    scratch_folder(const scratch_folder&) = delete;
    scratch_folder& operator=(const scratch_folder&) = delete;
};

}  // namespace

video_result make_video(const video_params& p) {
    if (!(p.fps > 0 && p.fps <= 1000)) throw error("video: fps must be in (0, 1000] (got " + short_number(p.fps) + ")");
    if (p.output.empty()) throw error("video: no output file given");
    std::string ext = fs::path(p.pattern).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    if (ext != ".png" && ext != ".exr")
        throw error("video: frame pattern '" + p.pattern + "' must name .png or .exr files");
    if (p.pattern.find('/') != std::string::npos)
        throw error("video: frame pattern '" + p.pattern + "' names files in " + p.dir + ", without a folder");
    frame_file_name(p.pattern, 0);  // a bad pattern throws here, before anything is looked for
    std::error_code ec;
    if (!fs::is_directory(p.dir, ec)) throw error(p.dir + ": no such folder");
    fs::path output(p.output);
    if (!output.parent_path().empty() && !fs::is_directory(output.parent_path(), ec))
        throw error(p.output + ": folder '" + output.parent_path().string() + "' does not exist");

    video_result result;
    result.ffmpeg = lab_detail::find_in_path("ffmpeg");
    if (result.ffmpeg.empty())
        throw error("ffmpeg not found in PATH: it assembles " + p.output +
                    " (Debian: apt-get install ffmpeg); the frames are untouched");

    std::vector<int64_t> frames;
    for (const fs::directory_entry& entry : fs::directory_iterator(p.dir, ec)) {
        int64_t frame = frame_of_file_name(p.pattern, entry.path().filename().string());
        if (frame >= 0 && entry.is_regular_file(ec)) frames.push_back(frame);
    }
    if (ec) throw error(p.dir + ": cannot list: " + ec.message());
    if (frames.empty()) throw error(p.dir + ": no frames named " + p.pattern);
    std::sort(frames.begin(), frames.end());
    result.first = frames.front(), result.last = frames.back();
    // A movie that silently skipped a frame a farm job failed to render would
    // jump there: every frame between the first and the last must be present.
    for (size_t i = 1; i < frames.size(); ++i)
        if (frames[i] != frames[i - 1] + 1)
            throw error(p.dir + ": frame " + std::to_string(frames[i - 1] + 1) + " (" +
                        frame_file_name(p.pattern, frames[i - 1] + 1) + ") is missing between frames " +
                        std::to_string(result.first) + " and " + std::to_string(result.last));

    // Opaque PNGs numbered from 0, so that ffmpeg's image reader needs no start number.
    scratch_folder scratch("sprune-video");
    for (size_t i = 0; i < frames.size(); ++i) {
        std::string name = (fs::path(p.dir) / frame_file_name(p.pattern, frames[i])).string();
        image img = read_image(name);
        if (i == 0) result.width = img.width, result.height = img.height;
        if (img.width != result.width || img.height != result.height)
            throw error(name + ": " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                        ", but the first frame is " + std::to_string(result.width) + "x" +
                        std::to_string(result.height));
        // Opaque: a frame with a background as it was rendered, a
        // transparent one (its colour associated) over black.
        img.opaque = true;
        write_image((scratch.path / frame_file_name("f%06d.png", int64_t(i))).string(), img);
    }

    // The temporary keeps the extension: ffmpeg picks the container by it
    // (and, with -y, replaces the empty file output_file made).
    output_file file(output.string(), output.extension().string());
    const fs::path tmp = file.temp_path();
    std::string log = (scratch.path / "ffmpeg.log").string();
    std::vector<std::string> args = {result.ffmpeg, "-nostdin", "-y", "-loglevel", "error",
                                     "-framerate", lab_detail::fmt("%.6g", p.fps),
                                     "-i", (scratch.path / "f%06d.png").string(),
                                     "-vf", "pad=ceil(iw/2)*2:ceil(ih/2)*2", "-pix_fmt", "yuv420p",
                                     tmp.string()};
    int status = lab_detail::run_program(args, log);
    if (status != 0 || !file.written()) {
        std::string first = lab_detail::first_line(log);
        throw error("ffmpeg failed making " + p.output + " (status " + std::to_string(status) + ")" +
                    (first.empty() ? (status == 0 ? std::string(": it wrote nothing") : std::string()) : ": " + first));
    }
    file.commit();
    return result;
}

}  // namespace sprune
