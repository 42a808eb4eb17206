// A test's fault injector, loaded with LD_PRELOAD into a sprune run: every
// rename fails with EXDEV, as it does where the temporary and the
// destination are on different filesystems. The writers' last step fails,
// after everything else has succeeded.
#include <cerrno>

extern "C" {

int rename(const char*, const char*) {
    errno = EXDEV;
    return -1;
}

int renameat(int, const char*, int, const char*) {
    errno = EXDEV;
    return -1;
}

int renameat2(int, const char*, int, const char*, unsigned) {
    errno = EXDEV;
    return -1;
}

}  // extern "C"
