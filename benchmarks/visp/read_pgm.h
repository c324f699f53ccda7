// A binary PGM (P5, 8 bits) into I, for the benchmarks' ViSP programs: vpImageIo's header pulls in
// OpenCV's, which they need not.
#pragma once
#include <fstream>
#include <string>

#include <visp3/core/vpImage.h>

static bool read_pgm(const char *path, vpImage<unsigned char> &I)
{
    std::ifstream in(path, std::ios::binary);
    std::string magic;
    int w = 0, h = 0, maxval = 0;
    in >> magic;
    for (int *v : {&w, &h, &maxval}) {
        in >> std::ws;
        while (in.peek() == '#')
            in.ignore(1 << 20, '\n'), in >> std::ws;
        in >> *v;
    }
    in.get(); // the one whitespace before the pixels
    if (!in || magic != "P5" || maxval != 255 || w <= 0 || h <= 0)
        return false;
    I.resize((unsigned)h, (unsigned)w);
    in.read(reinterpret_cast<char *>(I.bitmap), (std::streamsize)w * h);
    return (bool)in;
}
