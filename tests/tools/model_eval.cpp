// The C++ CPU twin's values for the Python package's tests (python/tests): reads a model file and
// queries from stdin, one per line, and prints the model's RGB value for each with 17 significant
// digits (compute/model/model_filter.h):
//   LEVEL X Y WIX WIY WIZ WOX WOY WOZ            PlaneModel of the texel's planes, unclamped
//   FILTER U V LOD WIX WIY WIZ WOX WOY WOZ       filtered_model_value (FILTER: texels or parameters)
#include <cstdio>
#include <iostream>
#include <sstream>
#include <string>

#include "base/error.h"
#include "model/model_file.h"
#include "model/model_filter.h"

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: btf_test_model_eval MODEL.btfm < queries\n");
        return 2;
    }
    try {
        const btf::ModelFile model = btf::read_model(argv[1]);
        std::string line;
        while (std::getline(std::cin, line)) {
            std::istringstream in(line);
            if (const auto filter = btf::parse_model_filter(line.substr(0, line.find(' ')))) {
                std::string name;
                double u = 0, v = 0, lod = 0;
                btf::Vec3 wi, wo;
                if (!(in >> name >> u >> v >> lod >> wi.x >> wi.y >> wi.z >> wo.x >> wo.y >> wo.z)) btf::fail("bad query line: ", line);
                const btf::Vec3 value = btf::filtered_model_value(model, *filter, u, v, lod, wi, wo);
                std::printf("%.17g %.17g %.17g\n", value.x, value.y, value.z);
                continue;
            }
            std::size_t level = 0;
            uint32_t x = 0, y = 0;
            btf::Vec3 wi, wo;
            if (!(in >> level >> x >> y >> wi.x >> wi.y >> wi.z >> wo.x >> wo.y >> wo.z)) btf::fail("bad query line: ", line);
            const btf::Vec3 v = btf::PlaneModel(model.shape, btf::texel_planes(model, level, x, y))(wi, wo);
            std::printf("%.17g %.17g %.17g\n", v.x, v.y, v.z);
        }
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "btf_test_model_eval: error: %s\n", e.what());
        return 1;
    }
}
