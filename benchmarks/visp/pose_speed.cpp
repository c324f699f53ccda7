// ViSP's warm-started pose for comparison with vservo's (bench_pose.py): microseconds per
// vpPose::computePose(LOWE) from the previous frame's pose, the median of seven batches.
//
// usage: pose_speed N_POINTS
//   the points lie on a circle of radius 0.06 m in the target's plane; the pose, camera and noise
//   are bench_pose.py's (800 px focal length, target 0.9 m away)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/vision/vpPose.h>

int main(int argc, char **argv)
{
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s N_POINTS\n", argv[0]);
        return 2;
    }
    const int n = std::atoi(argv[1]);
    const double px = 800.0;
    vpHomogeneousMatrix truth(0.03, -0.02, 0.9, 0.3, -0.4, 0.2); // (t, θu), as bench_pose's C_M_O
    std::mt19937 rng(n);
    std::normal_distribution<double> noise(0.0, 0.3 / px); // 0.3 px
    std::vector<vpPoint> points;
    for (int i = 0; i < n; i++) {
        double a = 2 * M_PI * i / n;
        vpPoint P(0.06 * std::cos(a), 0.06 * std::sin(a), 0.0);
        P.project(truth);
        P.set_x(P.get_x() + noise(rng));
        P.set_y(P.get_y() + noise(rng));
        points.push_back(P);
    }
    auto once = [&]() {
        vpPose pose;
        for (auto &P : points)
            pose.addPoint(P);
        vpHomogeneousMatrix cMo = truth; // warm: started from the previous frame's pose
        pose.computePose(vpPose::LOWE, cMo);
        return cMo[2][3];
    };
    int batch = 1;
    for (;;) { // batches long enough to time: 50 ms
        auto t0 = std::chrono::steady_clock::now();
        for (int k = 0; k < batch; k++)
            once();
        if (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() > 0.05)
            break;
        batch *= 2;
    }
    std::vector<double> us;
    for (int r = 0; r < 7; r++) {
        auto t0 = std::chrono::steady_clock::now();
        for (int k = 0; k < batch; k++)
            once();
        us.push_back(1e6 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / batch);
    }
    std::sort(us.begin(), us.end());
    std::printf("%.3f\n", us[3]);
    return 0;
}
