// Internal: finding and running the external programs sprune hands work to
// (gnuplot for plots, ffmpeg for movies). figure7.cpp, plots.cpp and
// video.cpp share these; none of them is needed to render.
#pragma once

#include <string>
#include <vector>

namespace sprune::lab_detail {

// The first executable called name in PATH, or empty.
std::string find_in_path(const std::string& name);

// A string as a gnuplot single-quoted literal ('' stands for ').
std::string gnuplot_quote(const std::string& s);

// The first lines of a gnuplot script that draws a PNG of width x height
// pixels to the variable png: pngcairo (anti-aliased, DejaVu Sans) where
// this gnuplot has it, else the plain png terminal.
std::string gnuplot_png_terminal(int width, int height);

// Runs args[0] (a path) with args, standard input from /dev/null and
// standard output and error to the file log, and waits for it. Returns its
// exit status, or 128 + the signal that killed it. Throws error when it
// cannot be started or waited for.
int run_program(const std::vector<std::string>& args, const std::string& log);

// The first line of a text file, empty if it cannot be read.
std::string first_line(const std::string& path);

// Runs `gnuplot -e "VARS; png = 'TMP'" SCRIPT`, the script writing its
// plot to the gnuplot variable png, then renames TMP to png: png is either
// untouched or complete. vars may be empty. Throws error when gnuplot is
// not in PATH ("gnuplot not found in PATH: it draws PNG (Debian: apt-get
// install gnuplot)" followed by missing_note), or when it fails (with the
// first line of its log, which is kept beside png as STEM.gnuplot.log; it
// is removed on success).
void run_gnuplot(const std::string& script, const std::string& png, const std::string& vars,
                 const std::string& missing_note = "");

}  // namespace sprune::lab_detail
