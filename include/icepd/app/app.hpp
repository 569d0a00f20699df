// Command-line front end (icepd run / check / --version).
#pragma once

namespace icepd {
int main_entry(int argc, char** argv);
}
