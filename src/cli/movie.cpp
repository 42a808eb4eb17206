// sprune movie: the receding plant as a movie, unpruned and pruned three
// ways, with the flicker each pruned way adds (recede); and the plant at a
// fixed camera with its pruning swept, the step change alone (sweep).
#include <cstdio>

#include "commands.h"
#include "sprune/lab/movie.h"

namespace sprune::cli {

namespace {

// The flags both subcommands share, bound to the movie's parameters.
void add_movie_flags(CLI::App* c, movie_params& p, bool& no_video) {
    c->add_option("-o,--output", p.dir, "output folder")->capture_default_str();
    c->add_option("--frames", p.frames, "F: frames, evenly spaced in log z")->capture_default_str();
    c->add_option("--leaves", p.leaves, "leaves of the built-in plant")->capture_default_str();
    c->add_option("--width", p.width, "image width in pixels")->capture_default_str();
    c->add_option("--height", p.height, "image height in pixels (z is measured in its pixels)")->capture_default_str();
    c->add_option("--spp", p.spp, "M: M x M samples per pixel (kmax = M * M)")->capture_default_str();
    c->add_option("--h", p.h, "z where half the leaves are pruned")->capture_default_str();
    c->add_option("--seed", p.seed, "seed of the plant and the samples (the same in every frame)")
        ->capture_default_str();
    c->add_option("--threads", p.threads, "render threads (0: all)")->capture_default_str();
    c->add_option("--fps", p.fps, "frames per second of the movies")->capture_default_str();
    c->add_option("--strip", p.strip_frames, "frames of the t = 0.1 area variant in strip.png (0: none)")
        ->capture_default_str();
    c->add_flag("--no-video", no_video, "no movies, even where ffmpeg is installed");
}

// what: the frames' distances, as the subcommand states them.
void print_result(const movie_params& p, const movie_result& r, const std::string& what) {
    std::printf("%zu frames, %s, %dx%d, %dx%d spp, %llu leaves (%.0f pixels tall at z = 1), %.1f s\n\n%s",
                r.z.size(), what.c_str(), p.width, p.height, p.spp, p.spp, (unsigned long long)p.leaves, r.plant_pixels, r.wall_seconds,
                r.table.c_str());
    if (!r.video_note.empty()) std::printf("\n%s\n", r.video_note.c_str());
    std::printf("wrote %s: frames, flicker.csv, movie.md%s%s\n", p.dir.c_str(), p.strip_frames > 0 ? ", strip.png" : "",
                r.variants.front().video.empty() ? "" : ", movies");
}

}  // namespace

void add_movie(CLI::App& command) {
    CLI::App* movie = &command;
    movie->require_subcommand(1);

    auto* recede = movie->add_subcommand(
        "recede", "the plant from z = 1 to 50: unpruned, t = 0, t = 0.1 by area and by opacity; flicker of each");
    auto p = std::make_shared<movie_params>();
    auto no_video = std::make_shared<bool>(false);
    add_movie_flags(recede, *p, *no_video);
    recede->add_option("--z-near", p->z_near, "z of the first frame")->capture_default_str();
    recede->add_option("--z-far", p->z_far, "z of the last frame")->capture_default_str();
    recede->add_option("--shutter", p->shutter,
                       "motion blur: the shutter open for this fraction of a frame (0: none), the camera receding over it")
        ->capture_default_str();
    recede->add_flag("--decompose", p->decompose,
                     "split each flicker into the camera's motion floor and the pruning step's change (one more "
                     "render a frame)");
    recede->add_option("--seeds", p->seeds,
                       "N: also render every frame with N - 1 other sample seeds and measure each pruned variant's "
                       "bias, its mean signed error over the seeds (N renders a frame and variant)")
        ->capture_default_str();
    recede->callback([p, no_video] {
        p->video = !*no_video;
        p->progress = true;
        movie_result r = make_recede_movie(*p);
        print_result(*p, r, "z = " + short_number(p->z_near) + " to " + short_number(p->z_far));
    });

    auto* sweep = movie->add_subcommand(
        "sweep", "the plant at a fixed camera, pruned from u = 0.5 to 0.05: the step change of each variant");
    auto s = std::make_shared<sweep_params>();
    auto sweep_no_video = std::make_shared<bool>(false);
    add_movie_flags(sweep, s->movie, *sweep_no_video);
    sweep->add_option("--u-first", s->u_first, "u of the first frame's plan")->capture_default_str();
    sweep->add_option("--u-last", s->u_last, "u of the last frame's plan (< u-first)")->capture_default_str();
    sweep->add_option("--camera-z", s->camera_z, "z of the camera, the same in every frame")->capture_default_str();
    sweep->callback([s, sweep_no_video] {
        s->movie.video = !*sweep_no_video;
        s->movie.progress = true;
        movie_result r = make_sweep_movie(*s);
        print_result(s->movie, r,
                     "u = " + short_number(s->u_first) + " to " + short_number(s->u_last) + ", the camera at z = " +
                         short_number(s->camera_z));
    });
}

}  // namespace sprune::cli
