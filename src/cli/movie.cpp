// sprune movie recede: the receding plant as a movie, unpruned and pruned
// three ways, with the flicker each pruned way adds.
#include <cstdio>

#include "commands.h"
#include "sprune/lab/movie.h"

namespace sprune::cli {

void add_movie(CLI::App& command) {
    CLI::App* movie = &command;
    movie->require_subcommand(1);
    auto* c = movie->add_subcommand(
        "recede", "the plant from z = 1 to 50: unpruned, t = 0, t = 0.1 by area and by opacity; flicker of each");
    auto p = std::make_shared<movie_params>();
    auto no_video = std::make_shared<bool>(false);
    c->add_option("-o,--output", p->dir, "output folder")->capture_default_str();
    c->add_option("--frames", p->frames, "F: frames, evenly spaced in log z")->capture_default_str();
    c->add_option("--z-near", p->z_near, "z of the first frame")->capture_default_str();
    c->add_option("--z-far", p->z_far, "z of the last frame")->capture_default_str();
    c->add_option("--leaves", p->leaves, "leaves of the built-in plant")->capture_default_str();
    c->add_option("--width", p->width, "image width in pixels")->capture_default_str();
    c->add_option("--height", p->height, "image height in pixels (z is measured in its pixels)")->capture_default_str();
    c->add_option("--spp", p->spp, "M: M x M samples per pixel (kmax = M * M)")->capture_default_str();
    c->add_option("--h", p->h, "z where half the leaves are pruned")->capture_default_str();
    c->add_option("--seed", p->seed, "seed of the plant and the samples (the same in every frame)")
        ->capture_default_str();
    c->add_option("--threads", p->threads, "render threads (0: all)")->capture_default_str();
    c->add_option("--fps", p->fps, "frames per second of the movies")->capture_default_str();
    c->add_option("--strip", p->strip_frames, "frames of the t = 0.1 area variant in strip.png (0: none)")
        ->capture_default_str();
    c->add_flag("--no-video", *no_video, "no movies, even where ffmpeg is installed");
    c->add_flag("--decompose", p->decompose,
                "split each flicker into the camera's motion floor and the pruning step's change (one more render a frame)");
    c->callback([p, no_video] {
        p->video = !*no_video;
        p->progress = true;
        movie_result r = make_recede_movie(*p);
        std::printf("%zu frames, z = %g to %g, %dx%d, %dx%d spp, %llu leaves (%.0f pixels tall at z = 1), %.1f s\n\n%s",
                    r.z.size(), p->z_near, p->z_far, p->width, p->height, p->spp, p->spp,
                    (unsigned long long)p->leaves, r.plant_pixels, r.wall_seconds, r.table.c_str());
        if (!r.video_note.empty()) std::printf("\n%s\n", r.video_note.c_str());
        std::printf("wrote %s: frames, flicker.csv, movie.md%s%s\n", p->dir.c_str(),
                    p->strip_frames > 0 ? ", strip.png" : "", r.variants.front().video.empty() ? "" : ", movies");
    });
}

}  // namespace sprune::cli
