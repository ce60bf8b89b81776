// UBO2014 .btf files for the cross-check with an independent reader (tests/ubo2014_crosscheck.py):
// writes, into DIR, the variants that btf-extractor (Velinov's btf.hh) reads, each NAME.btf beside
// NAME.npy, this project's reader's decoded images (float32, shape (samples, height, width, 3), sample
// = view * lights + light, row 0 the file's row 0, RGB), and lists the names on stdout.
#include <cstdio>
#include <fstream>
#include <string>
#include <vector>

#include "base/error.h"
#include "data/dataset.h"
#include "ubo2014_writer.h"

namespace {

// NumPy's .npy format, version 1.0: magic, header length, a Python dict literal padded to 64 bytes.
void write_npy(const std::string& file, const std::vector<float>& values, const std::vector<std::size_t>& shape) {
    std::string dims;
    for (std::size_t d : shape) dims += std::to_string(d) + ", ";
    std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + dims + "), }";
    const std::size_t unpadded = 10 + header.size() + 1;
    header.append((64 - unpadded % 64) % 64, ' ');
    header += '\n';
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write("\x93NUMPY\x01\x00", 8);
    const auto length = static_cast<uint16_t>(header.size());
    out.write(reinterpret_cast<const char*>(&length), 2);
    out << header;
    out.write(reinterpret_cast<const char*>(values.data()), std::streamsize(values.size() * sizeof(float)));
    if (!out.good()) btf::fail("cannot write ", file);
}

}  // namespace

int main(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: btf_test_ubo2014_files DIR\n");
        return 2;
    }
    try {
        const std::string dir = argv[1];
        // btf.hh needs as many lights as views and the cosine flag set (it has no cosine division).
        struct Named {
            std::string name;
            btf::test::Ubo2014Spec spec;
        };
        std::vector<Named> files;
        btf::test::Ubo2014Spec s;
        s.width = 6, s.height = 4, s.colour_model = 11, s.components = {4, 2, 1};
        files.push_back({"dfmf08fcr-half-model11", s});
        s = {};
        s.width = 5, s.height = 7, s.colour_model = 0, s.scalar_bytes = 4, s.components = {3, 3, 2};
        files.push_back({"dfmf08fcr-float-rgb", s});
        s = {};
        s.signature = "FMF12FCER", s.log_values = true, s.components = {4};
        files.push_back({"fmf12fcer-half-log", s});
        s = {};
        s.signature = "FMF06FC", s.scalar_bytes = 4, s.components = {3};
        files.push_back({"fmf06fc-float", s});
        s = {};
        s.signature = "FMF06FCR", s.components = {2};
        files.push_back({"fmf06fcr-half", s});
        for (Named& f : files) {
            f.spec.seed = f.name.size();
            const std::string btf_file = dir + "/" + f.name + ".btf";
            btf::test::write_ubo2014(f.spec, btf_file);
            const btf::Dataset d = btf::Dataset::open(btf_file);
            std::vector<float> values;
            for (std::size_t i = 0; i < d.sample_count(); ++i) {
                const btf::Image image = d.read_image(i);
                values.insert(values.end(), image.pixels.begin(), image.pixels.end());
            }
            write_npy(dir + "/" + f.name + ".npy", values, {d.sample_count(), d.height(), d.width(), 3});
            std::printf("%s\n", f.name.c_str());
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "btf_test_ubo2014_files: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
