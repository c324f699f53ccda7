// ViSP's own way of doing what `vservo track SOURCE --poses` does: follow the dots of a target
// through an image sequence with vpDot2, and compute each frame's pose with vpPose (DeMenthon then
// Lowe on the first frame, Lowe warm-started from the last pose after). bench_tracking.py builds
// it where libvisp-dev is installed and times the whole process beside vservo's (issue 14).
//
// usage: track_pose PATTERN FIRST LAST INIT_CSV MODEL_CSV PX PY U0 V0 OUT_CSV
//   PATTERN  a printf pattern of the images (…/image.%04d.pgm), frames FIRST..LAST
//   INIT_CSV dot,u,v: the first frame's clicks; MODEL_CSV dot,x,y,z: the dots in the target frame
//   OUT_CSV  frame,tx,ty,tz,tux,tuy,tuz (metres, radians), as vservo's poses.csv names them
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <visp3/blob/vpDot2.h>
#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpImage.h>
#include <visp3/vision/vpPose.h>

#include "read_pgm.h"

static std::map<int, std::vector<double>> read_rows(const char *path)
{
    std::map<int, std::vector<double>> rows;
    std::ifstream in(path);
    std::string line;
    std::getline(in, line); // the header
    while (std::getline(in, line)) {
        std::stringstream cells(line);
        std::string cell;
        std::getline(cells, cell, ',');
        int id = std::stoi(cell);
        while (std::getline(cells, cell, ','))
            rows[id].push_back(std::stod(cell));
    }
    return rows;
}

int main(int argc, char **argv)
{
    if (argc != 11) {
        std::fprintf(stderr, "usage: %s PATTERN FIRST LAST INIT_CSV MODEL_CSV PX PY U0 V0 OUT_CSV\n", argv[0]);
        return 2;
    }
    const int first = std::atoi(argv[2]), last = std::atoi(argv[3]);
    std::map<int, std::vector<double>> init = read_rows(argv[4]), model = read_rows(argv[5]);
    vpCameraParameters cam(std::atof(argv[6]), std::atof(argv[7]), std::atof(argv[8]), std::atof(argv[9]));
    std::FILE *out = std::fopen(argv[10], "w");
    if (!out) {
        std::perror(argv[10]);
        return 1;
    }
    std::fprintf(out, "frame,tx,ty,tz,tux,tuy,tuz\n");
    char name[4096];
    vpImage<unsigned char> I;
    std::vector<vpDot2> dots(init.size());
    std::vector<int> ids;
    vpHomogeneousMatrix cMo;
    for (int k = first; k <= last; k++) {
        std::snprintf(name, sizeof name, argv[1], k);
        if (!read_pgm(name, I)) {
            std::fprintf(stderr, "%s: not a binary 8-bit PGM\n", name);
            return 1;
        }
        size_t i = 0;
        for (auto &row : init) {
            if (k == first) {
                ids.push_back(row.first);
                dots[i].initTracking(I, vpImagePoint(row.second[1], row.second[0])); // (row, column)
            } else {
                dots[i].track(I);
            }
            i++;
        }
        vpPose pose;
        for (size_t j = 0; j < dots.size(); j++) {
            const std::vector<double> &X = model[ids[j]];
            vpPoint P(X[0], X[1], X[2]);
            vpImagePoint cog = dots[j].getCog(); // to normalised coordinates (no distortion), as
            P.set_x((cog.get_u() - cam.get_u0()) / cam.get_px()); // vpPixelMeterConversion does:
            P.set_y((cog.get_v() - cam.get_v0()) / cam.get_py()); // its header needs OpenCV's
            pose.addPoint(P);
        }
        pose.computePose(k == first ? vpPose::DEMENTHON_LOWE : vpPose::LOWE, cMo);
        vpThetaUVector tu(cMo);
        std::fprintf(out, "%d,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", k - first, cMo[0][3], cMo[1][3], cMo[2][3],
                     tu[0], tu[1], tu[2]);
    }
    std::fclose(out);
    return 0;
}
