#include "test_support.h"

#include <iostream>

#include "data/dataset.h"
#include "fit/fitter.h"
#include "synth/synth.h"

#include <array>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <stdexcept>
#include <sys/wait.h>
#include <unistd.h>
#include <zip.h>

#include <cmath>

#include "base/error.h"
#include "data/bonn_layout.h"

namespace btf::test {
namespace fs = std::filesystem;

namespace {
fs::path from_env(const char* variable, const char* fallback) {
    const char* v = std::getenv(variable);
    return fs::path(v && *v ? v : fallback);
}
}  // namespace

fs::path shared_data_dir() { return from_env("BTF_SHARED_DATA", BTF_SHARED_DATA_DEFAULT); }
fs::path shared_tools_dir() { return from_env("BTF_SHARED_TOOLS", BTF_SHARED_TOOLS_DEFAULT); }
fs::path cli_dir() { return from_env("BTF_CLI_DIR", BTF_CLI_DIR); }

TempDir::TempDir() {
    static std::atomic<int> counter{0};
    std::random_device rd;
    for (int attempt = 0; attempt < 100; ++attempt) {
        fs::path p = fs::temp_directory_path() /
                     ("btf-test-" + std::to_string(getpid()) + "-" + std::to_string(counter++) + "-" +
                      std::to_string(rd() % 100000));
        if (fs::create_directory(p)) {
            path_ = p;
            return;
        }
    }
    throw std::runtime_error("could not create a temporary folder");
}

TempDir::~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
}

CommandResult run_command(const std::string& command_line) {
    CommandResult result;
    FILE* pipe = popen((command_line + " 2>&1").c_str(), "r");
    if (!pipe) throw std::runtime_error("popen failed for: " + command_line);
    std::array<char, 4096> buffer{};
    std::size_t n;
    while ((n = fread(buffer.data(), 1, buffer.size(), pipe)) > 0) result.output.append(buffer.data(), n);
    const int status = pclose(pipe);
    result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    return result;
}

std::string error_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "(no btf::Error thrown)";
}

void write_file(const fs::path& file, const std::string& bytes) {
    std::ofstream out(file, std::ios::binary);
    out << bytes;
    if (!out) throw std::runtime_error("could not write " + file.string());
}

std::vector<fs::path> write_bonn_dataset(const fs::path& dir, const std::vector<Angles>& lights,
                                         const std::vector<Angles>& views, uint32_t width, uint32_t height,
                                         PixelFormat format,
                                         const std::function<float(uint32_t, uint32_t, uint32_t, std::size_t)>& value) {
    const char* ext = format == PixelFormat::uint8 || format == PixelFormat::uint16 ? ".png" : ".exr";
    std::vector<fs::path> files;
    for (std::size_t v = 0; v < views.size(); ++v)
        for (std::size_t l = 0; l < lights.size(); ++l) {
            const std::size_t sample = v * lights.size() + l;
            Image image(width, height, 3);
            for (uint32_t y = 0; y < height; ++y)
                for (uint32_t x = 0; x < width; ++x)
                    for (uint32_t c = 0; c < 3; ++c) image.at(x, y, c) = value(x, y, c, sample);
            const fs::path file = dir / bonn_image_path(sample, {lights[l], views[v]}, ext);
            fs::create_directories(file.parent_path());
            write_image(file, image, format);
            files.push_back(file);
        }
    return files;
}

float test_pattern(uint32_t x, uint32_t y, uint32_t c, std::size_t sample) {
    const double s = static_cast<double>(sample);
    return static_cast<float>(0.5 + 0.4 * std::sin(0.7 * x + 0.3 * y * (c + 1) + 0.9 * s) * std::cos(0.2 * s + c));
}

void zip_folder(const fs::path& dir, const fs::path& archive) {
    int error = 0;
    zip_t* z = zip_open(archive.c_str(), ZIP_CREATE | ZIP_EXCL, &error);
    if (!z) throw std::runtime_error("cannot create " + archive.string());
    for (const auto& entry : fs::recursive_directory_iterator(dir)) {
        if (!entry.is_regular_file()) continue;
        const std::string name = fs::relative(entry.path(), dir).generic_string();
        zip_source_t* src = zip_source_file(z, entry.path().c_str(), 0, -1);
        if (!src || zip_file_add(z, name.c_str(), src, ZIP_FL_OVERWRITE) < 0) {
            zip_discard(z);
            throw std::runtime_error("cannot add " + name + " to " + archive.string());
        }
    }
    if (zip_close(z) != 0) throw std::runtime_error("cannot write " + archive.string());
}

std::string python_with_numpy() {
    const char* v = std::getenv("BTF_PYTHON");
    return v && *v ? v : "/usr/bin/python3";
}

TextureMap identity_map(uint32_t exemplar_width, uint32_t exemplar_height, uint32_t copies_x, uint32_t copies_y) {
    TextureMap map{exemplar_width * copies_x, exemplar_height * copies_y, exemplar_width, exemplar_height, {}};
    for (uint32_t y = 0; y < map.height; ++y)
        for (uint32_t x = 0; x < map.width; ++x) map.coords.insert(map.coords.end(), {x % exemplar_width, y % exemplar_height});
    return map;
}

TextureMap scrambled_map(uint32_t exemplar_width, uint32_t exemplar_height, uint32_t width, uint32_t height, uint32_t seed) {
    TextureMap map{width, height, exemplar_width, exemplar_height, {}};
    std::mt19937 rng(seed);
    for (std::size_t i = 0; i < std::size_t{width} * height; ++i)
        map.coords.insert(map.coords.end(), {uint32_t(rng() % exemplar_width), uint32_t(rng() % exemplar_height)});
    return map;
}

}  // namespace btf::test

// LeakSanitizer's suppressions for the test suite (-DBTF_SANITIZE=address), third-party code only:
// leaks of our own objects must still be found.
// - lavapipe keeps the device memory of a Context abandoned after a fence timeout
//   (VulkanSubmit.FenceTimeoutIsAnError leaks it on purpose: the device may still be using it).
//   Undestroyed Vulkan objects of ours are reported by the validation layers, which tests check.
// - OpenImageIO 2.4 keeps a per-thread error string that it never frees.
extern "C" const char* __lsan_default_suppressions();
extern "C" const char* __lsan_default_suppressions() {
    return "leak:libvulkan_lvp.so\n"
           "leak:OpenImageIO_v2_4::ImageInput::geterror\n";
}

namespace btf::test {

SyntheticFit::SyntheticFit(const std::string& preset, uint32_t size, std::size_t view_step, uint32_t tile)
    : ctx([] {
          vk::ContextOptions o;
          o.validation = true;
          return o;
      }()) {
    SynthOptions so;
    so.preset = preset;
    so.width = so.height = size;
    const DirectionSet bonn = DirectionSet::bonn81();
    std::vector<Vec3> views;
    for (std::size_t v = 0; v < bonn.size(); v += view_step) views.push_back(bonn[v]);
    write_synth_bonn(SynthMaterial::create(so), bonn, DirectionSet::from_vectors(views), dir / "data");
    StoreOptions store_options;
    store_options.tile_size = tile;
    store.emplace(LevelStore::build(Dataset::open(dir / "data"), dir / "store", store_options));
}

}  // namespace btf::test

namespace btf::test {

void expect_optimal_keeps_up_with_halfway_and_beats_one_mode(const vk::Context& ctx, const LevelStore& store,
                                                             const std::string& label, double k1_margin) {
    auto fit = [&](ModelShape shape) {
        FitOptions o;
        o.shape = shape;
        o.iterations = 60;
        o.prune_rms = 0;
        return fit_store(ctx, store, o);
    };
    const FitResult optimal = fit({8, 3, Reparam::optimal});
    const FitResult halfway = fit({8, 3, Reparam::halfway});
    const FitResult univariate = fit({8, 1, Reparam::optimal});
    for (std::size_t l = 0; l < optimal.levels.size(); ++l) {
        const double o = optimal.levels[l].rms, h = halfway.levels[l].rms, u = univariate.levels[l].rms;
        std::cout << label << " level " << optimal.levels[l].level << ": optimal " << o << ", halfway " << h << " (" << h / o
                  << "x), K = 1 " << u << " (" << u / o << "x)\n";
        // The root: no worse than halfway's, which is one of the warm-up's candidates (the angles held
        // for every step: then equal).
        if (l == 0) {
            EXPECT_LE(o, h) << label << " level " << optimal.levels[l].level;
        }
        EXPECT_LT(o, 1.03 * h) << label << " level " << optimal.levels[l].level;
        EXPECT_LT(k1_margin * o, u) << label << " level " << optimal.levels[l].level;
    }
}

}  // namespace btf::test
