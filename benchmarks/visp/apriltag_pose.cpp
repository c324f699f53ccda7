// ViSP's own way of doing what vservo's tag tracking and pose do on one image: vpDetectorAprilTag
// finds the 36h11 tags and gives each tag's pose (its default: a homography, then virtual visual
// servoing). bench_tags.py builds it where libvisp-dev is installed and times it beside vservo's
// detection + pose (issue 28).
//
// usage: apriltag_pose IMAGE.pgm SIZE PX PY U0 V0 REPEAT
//   prints the milliseconds a frame took (the median of REPEAT runs), then one line a tag:
//   id tx ty tz tux tuy tuz (metres, radians; ViSP's tag frame)
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include <visp3/core/vpCameraParameters.h>
#include <visp3/core/vpImage.h>
#include <visp3/core/vpPoseVector.h>
#include <visp3/detection/vpDetectorAprilTag.h>

#include "read_pgm.h"

int main(int argc, char **argv)
{
    if (argc != 8) {
        std::fprintf(stderr, "usage: apriltag_pose IMAGE.pgm SIZE PX PY U0 V0 REPEAT\n");
        return 2;
    }
    vpImage<unsigned char> I;
    if (!read_pgm(argv[1], I)) {
        std::fprintf(stderr, "%s: not a binary 8-bit PGM\n", argv[1]);
        return 2;
    }
    const double size = std::atof(argv[2]);
    vpCameraParameters cam(std::atof(argv[3]), std::atof(argv[4]), std::atof(argv[5]), std::atof(argv[6]));
    const int repeat = std::atoi(argv[7]);
    vpDetectorAprilTag detector(vpDetectorAprilTag::TAG_36h11);
    std::vector<vpHomogeneousMatrix> cMo;
    std::vector<double> ms;
    for (int k = 0; k < repeat; ++k) {
        cMo.clear();
        auto t0 = std::chrono::steady_clock::now();
        detector.detect(I, size, cam, cMo);
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    std::printf("%.4f\n", ms[ms.size() / 2]);
    for (size_t i = 0; i < cMo.size(); ++i) {
        vpPoseVector p(cMo[i]);
        std::printf("%s %.9f %.9f %.9f %.9f %.9f %.9f\n", detector.getMessage(i).c_str(), p[0], p[1], p[2], p[3], p[4], p[5]);
    }
    return 0;
}
