// sprune: every output file (.sprune files, meshes, images, videos, plots,
// tables, scenes) is written atomically, through output_file.
#pragma once

#include <signal.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

namespace sprune {

// A file being written in place of destination: a temporary beside it,
// `.NAME.tmp.PID.RANDOM` + suffix (NAME shortened by name_within_limit
// where the whole would pass 255 bytes), created with O_EXCL (never a file or a
// symlink someone else put there). commit() makes it the destination:
// fsync, rename over it, fsync of the folder, so the destination is always
// either the old file or the complete new one. Destroyed without commit
// (an exception, a failed write), it removes its temporary.
//
// After its rename, commit() removes the temporaries of the same
// destination (and suffix) left by writers that died before theirs: those
// whose pid no longer exists on this machine. Live writers' temporaries
// (the last rename wins, as it would anyway), this process's own, and names
// that only look alike are kept. Pids are this machine's: writers on other
// machines sharing the folder (NFS) look dead here; don't share a
// destination between machines.
// A path removed if the process is interrupted while the object lives (see
// remove_temporaries_on_signals): a file, or a folder with the files in it.
class interrupt_cleanup {
public:
    interrupt_cleanup() = default;
    interrupt_cleanup(const std::string& path, bool folder) { cover(path, folder); }
    ~interrupt_cleanup() { release(); }
    interrupt_cleanup(const interrupt_cleanup&) = delete;
    interrupt_cleanup& operator=(const interrupt_cleanup&) = delete;
    // Covers path (and no longer the one covered before).
    void cover(const std::string& path, bool folder);
    // Stops covering the path (it has been renamed into place, or removed).
    void release();

private:
    int slot_ = -1;
};

// A child process (ffmpeg, gnuplot, a forked measurement) that the handlers
// below pass SIGINT, SIGTERM and SIGHUP on to while it is covered, so that a
// kill of sprune alone does not leave it running (Ctrl-C reaches the whole
// process group anyway). Start the child and cover it while interrupts are
// held (interrupts_held), the child itself with the mask from before; keep
// it covered until it has been waited for. At most 64 at once.
class interrupt_child {
public:
    interrupt_child() = default;
    ~interrupt_child() { release(); }
    interrupt_child(const interrupt_child&) = delete;
    interrupt_child& operator=(const interrupt_child&) = delete;
    void cover(long pid);
    void release();

private:
    int slot_ = -1;
};

// SIGINT, SIGTERM and SIGHUP held (pending, not lost) while alive: what
// must not be split by the handlers (a temporary made and covered, a child
// started and covered). Blocked in this thread, and deferred in every other:
// a handler that runs on another thread (a TBB worker) while any holder is
// alive returns at once, and the last holder to end raises the signal again.
// previous_mask() is the mask from before, for a spawned child to start
// with; a forked child calls in_child() first.
class interrupts_held {
public:
    interrupts_held();
    ~interrupts_held();
    interrupts_held(const interrupts_held&) = delete;
    interrupts_held& operator=(const interrupts_held&) = delete;
    const sigset_t& previous_mask() const { return before_; }
    // In a forked child, its one thread: holds nothing any more (the count
    // and any deferred signal were the parent's) and restores the mask.
    void in_child();

private:
    sigset_t before_;
    bool held_ = true;
};

// Installs handlers of SIGINT, SIGTERM and SIGHUP that stop every covered
// child (interrupt_child) and remove every live
// output_file's temporary and every interrupt_cleanup's path, then end the
// process by the same signal. For a program (the CLI); a library user
// (Python) keeps its own handlers.
void remove_temporaries_on_signals();

class output_file {
public:
    // suffix ends the temporary's name: the extension, for a program that
    // picks the format by it (OpenImageIO, ffmpeg, gnuplot). Throws error
    // "DESTINATION: cannot create a temporary file: WHY".
    explicit output_file(const std::string& destination, const std::string& suffix = "");
    ~output_file();
    output_file(const output_file&) = delete;
    output_file& operator=(const output_file&) = delete;

    // The temporary's path, for a program that writes it by name (it may
    // replace the file; commit() syncs whatever is there then).
    const std::string& temp_path() const { return temp_; }
    int fd() const { return fd_; }
    // Whether the temporary is a regular file with something in it: it is
    // created empty, so a program that exits 0 without writing leaves it so.
    bool written() const;

    // Writes all bytes at offset; throws error "DESTINATION: write failed: WHY".
    void write_at(const void* data, size_t bytes, uint64_t offset);
    void commit();

private:
    std::string destination_, folder_, name_, suffix_, temp_;
    int fd_ = -1;
    bool committed_ = false;
    interrupt_cleanup cleanup_;
};

// A name to which `added` bytes can be appended within NAME_MAX (255
// bytes): name itself where it fits, else its first bytes (cut at a UTF-8
// character's start), "~" and 16 hex digits of a hash of the whole name, so
// that two long names sharing their start stay apart. Temporaries spell a
// long destination name so (".NAME.tmp.PID.RANDOM" adds up to 25 bytes and
// the suffix), and so does a file named after an output (gnuplot's log).
std::string name_within_limit(const std::string& name, size_t added);

// The pid in the name `file` of a temporary output_file makes for
// destination name `name` and suffix; 0 when it is not one (another file,
// or a name that only looks alike).
long temporary_owner(std::string_view file, const std::string& name, const std::string& suffix = "");

// Writes the bytes of text (any bytes: text or binary) to path through an
// output_file. Throws error naming the path, and leaves no temporary file,
// on failure.
void write_text_file(const std::string& path, const std::string& text);

// Opens path for reading, refusing at once what is not a regular file: a
// FIFO (which would block until a writer came), a socket, a device, a
// folder. Opened without blocking, then checked by fstat, so there is no
// moment between the check and the open. Returns the descriptor
// (close-on-exec, blocking reads again); the caller closes it. Throws error
// "PATH: not a regular file (a FIFO)" (or a socket, ...), or
// "PATH: cannot open: WHY".
int open_regular_file(const std::string& path);
// The whole of a regular file, opened by open_regular_file. Throws error
// naming the path.
std::string read_regular_file(const std::string& path);
// For a library that opens files by name itself (OpenImageIO): throws
// open_regular_file's error where it would refuse path.
void check_regular_file(const std::string& path);

// Creates the folder dir and its parents where missing. Throws error
// "DIR: cannot create folder: WHY" when that fails or dir is not a folder.
void create_output_folder(const std::string& dir);

}  // namespace sprune
