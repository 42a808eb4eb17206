// sprune video: a folder of rendered frames as a movie, through ffmpeg.
#include <cstdio>

#include "commands.h"
#include "sprune/lab/video.h"

namespace sprune::cli {

void add_video(CLI::App& command) {
    CLI::App* c = &command;
    auto p = std::make_shared<video_params>();
    c->add_option("dir", p->dir, "the frames' folder (every frame from the first to the last must be there)")
        ->required();
    c->add_option("-o,--output", p->output, "the movie, e.g. movie.mp4 (ffmpeg picks the container by extension)")
        ->required();
    c->add_option("--fps", p->fps, "frames per second")->capture_default_str();
    c->add_option("--pattern", p->pattern,
                  "the frames' file names, with %d or %0Nd for the frame number; .png, or .exr (converted to "
                  "sRGB PNG by sprune, as `render -o x.png` would write it)")
        ->capture_default_str();
    c->callback([p] {
        video_result r;
        try {
            r = make_video(*p);
        } catch (const error& e) {
            throw error(one_line(e.what()));  // an image reader's or ffmpeg's message may span lines
        }
        std::printf("wrote %s: frames %lld to %lld (%lld), %dx%d, %g fps, by %s\n", p->output.c_str(),
                    (long long)r.first, (long long)r.last, (long long)(r.last - r.first + 1), r.width, r.height,
                    p->fps, r.ffmpeg.c_str());
    });
}

}  // namespace sprune::cli
