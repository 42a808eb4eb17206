// Linked with every object of sprune_render (whole archive) and without
// sprune_lab: the link fails if the renderer uses anything of the lab
// (CMakeLists.txt, sprune_render_alone; tests/test_layout.cpp checks the
// includes).
int main() { return 0; }
