#include "model/model_file.h"

#include <cmath>
#include <cstring>
#include <fstream>

#include <Imath/half.h>
#include <xxhash.h>

#include "base/durable_file.h"
#include "base/error.h"

namespace btf {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr char kMagic[8] = {'B', 'T', 'F', 'S', 'R', 'B', 'F', '\0'};
constexpr std::size_t kAlign = 16;

std::size_t align(std::size_t n) { return (n + kAlign - 1) / kAlign * kAlign; }

std::size_t plane_of_lobe(const ModelShape& s, uint32_t j) { return 1 + std::size_t{j} * (1 + s.modes); }

json header_of(const ModelFile& m) {
    json levels = json::array();
    for (const ModelLevel& l : m.levels) levels.push_back({{"width", l.width}, {"height", l.height}, {"rms", l.rms}});
    return {{"format", "btf-srbf-model"},
            {"version", kModelFormatVersion},
            {"lobes", m.shape.lobes},
            {"modes", m.shape.modes},
            {"reparam", std::string(reparam_name(m.shape.reparam))},
            {"precision", std::string(precision_name(m.precision))},
            {"frame", "tangent: x along image rows, y up the image, z the surface normal"},
            {"color", m.color},
            {"planes", model_plane_count(m.shape)},
            {"first_level", m.first_level},
            {"levels", levels},
            {"source", {{"name", m.source_name}, {"key", m.source_key}}},
            {"software", m.software},
            {"fit", m.fit}};
}

// The header exactly as written (its size fixes the file's layout).
std::string header_text(const ModelFile& m) { return header_of(m).dump(1); }

std::size_t level_values(const ModelShape& shape, const ModelLevel& l) {
    return model_plane_count(shape) * std::size_t{l.width} * l.height * 4;
}

// Checks what a model must be before it is written or after it is read.
void validate(const ModelFile& m, const std::string& where) {
    m.shape.validate();
    require(!m.levels.empty(), where, ": the model has no levels");
    require(m.color == "stored" || m.color == "srgb-decoded", where, ": color must be \"stored\" or \"srgb-decoded\", got \"",
            m.color, "\"");
    for (std::size_t l = 0; l < m.levels.size(); ++l) {
        const ModelLevel& level = m.levels[l];
        require(level.width > 0 && level.height > 0, where, ": level ", l, " has no texels");
        if (l > 0) {
            const ModelLevel& up = m.levels[l - 1];
            require(level.width == std::max(1u, up.width / 2) && level.height == std::max(1u, up.height / 2), where,
                    ": level ", l, " is ", level.width, "x", level.height, ", not half of level ", l - 1, " (", up.width,
                    "x", up.height, ")");
        }
        require(level.planes.size() == level_values(m.shape, level), where, ": level ", l, " holds ", level.planes.size(),
                " values, ", m.shape.describe(), " at ", level.width, "x", level.height, " needs ",
                level_values(m.shape, level));
        const std::size_t texels = std::size_t{level.width} * level.height;
        for (std::size_t i = 0; i < level.planes.size(); ++i)
            require(std::isfinite(level.planes[i]), where, ": level ", l, " value ", i, " is not finite");
        for (uint32_t j = 0; j < m.shape.lobes; ++j)
            for (uint32_t k = 0; k < m.shape.modes; ++k) {
                const float* plane = level.planes.data() + (plane_of_lobe(m.shape, j) + 1 + k) * texels * 4;
                for (std::size_t t = 0; t < texels; ++t) {
                    const float* p = plane + t * 4;
                    const double v[4] = {p[0], p[1], p[2], p[3]};
                    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
                    require(std::abs(n - 1.0) <= 1e-3, where, ": level ", l, " texel ", t, " lobe ", j, " mode ", k,
                            ": centre has length ", n, " (must be unit)");
                    require(v[3] >= SRBF_LAMBDA_MIN * (1 - 1e-3) && v[3] <= SRBF_LAMBDA_MAX * (1 + 1e-3), where, ": level ",
                            l, " texel ", t, " lobe ", j, " mode ", k, ": bandwidth ", v[3], " is outside [",
                            SRBF_LAMBDA_MIN, ", ", SRBF_LAMBDA_MAX, "]");
                }
            }
    }
}

}  // namespace

std::size_t model_plane_count(const ModelShape& shape) { return 1 + std::size_t{shape.lobes} * (1 + shape.modes); }

std::vector<float> params_to_planes(const ModelShape& shape, std::span<const double> params, std::size_t texels) {
    const std::size_t P = shape.param_count();
    require(params.size() == texels * P, "params_to_planes: ", params.size(), " values for ", texels, " texels x ", P);
    std::vector<float> planes(model_plane_count(shape) * texels * 4, 0.0f);
    auto at = [&](std::size_t plane, std::size_t t) { return planes.data() + (plane * texels + t) * 4; };
    for (std::size_t t = 0; t < texels; ++t) {
        const SrbfTexel m = decode_params(shape, params.subspan(t * P, P));
        for (uint32_t k = 0; k < shape.modes; ++k) at(0, t)[k] = static_cast<float>(m.alpha[k]);
        for (uint32_t j = 0; j < shape.lobes; ++j) {
            const SrbfLobe& lobe = m.lobes[j];
            float* f = at(plane_of_lobe(shape, j), t);
            f[0] = static_cast<float>(lobe.amplitude.x), f[1] = static_cast<float>(lobe.amplitude.y),
            f[2] = static_cast<float>(lobe.amplitude.z);
            for (uint32_t k = 0; k < shape.modes; ++k) {
                float* c = at(plane_of_lobe(shape, j) + 1 + k, t);
                const Vec3 xi = glm::normalize(lobe.centre[k]);
                c[0] = static_cast<float>(xi.x), c[1] = static_cast<float>(xi.y), c[2] = static_cast<float>(xi.z);
                c[3] = static_cast<float>(lobe.bandwidth[k]);
            }
        }
    }
    return planes;
}

std::vector<double> planes_to_params(const ModelShape& shape, std::span<const float> planes, std::size_t texels) {
    require(planes.size() == model_plane_count(shape) * texels * 4, "planes_to_params: ", planes.size(), " values for ",
            texels, " texels of ", model_plane_count(shape), " planes");
    auto at = [&](std::size_t plane, std::size_t t) { return planes.data() + (plane * texels + t) * 4; };
    std::vector<double> params;
    params.reserve(texels * shape.param_count());
    for (std::size_t t = 0; t < texels; ++t) {
        SrbfTexel m;
        for (uint32_t k = 0; k < shape.modes; ++k) m.alpha[k] = at(0, t)[k];
        m.lobes.resize(shape.lobes);
        for (uint32_t j = 0; j < shape.lobes; ++j) {
            const float* f = at(plane_of_lobe(shape, j), t);
            m.lobes[j].amplitude = {f[0], f[1], f[2]};
            for (uint32_t k = 0; k < shape.modes; ++k) {
                const float* c = at(plane_of_lobe(shape, j) + 1 + k, t);
                m.lobes[j].centre[k] = {c[0], c[1], c[2]};
                m.lobes[j].bandwidth[k] = c[3];
            }
        }
        const auto p = encode_params(shape, m);
        params.insert(params.end(), p.begin(), p.end());
    }
    return params;
}

std::size_t model_file_bytes(const ModelFile& model) {
    std::size_t bytes = align(16 + header_text(model).size());
    for (const ModelLevel& l : model.levels) bytes += align(level_values(model.shape, l) * bytes_per_value(model.precision));
    return bytes + 8;
}

ModelFile as_stored(ModelFile model) {
    if (model.precision == Precision::fp16)
        for (ModelLevel& l : model.levels)
            for (float& v : l.planes) v = float(Imath::half(v));
    return model;
}

void write_model(const fs::path& file, const ModelFile& model) {
    validate(model, file.string());
    std::vector<char> out(kMagic, kMagic + 8);
    auto put_u32 = [&](uint32_t v) {
        char b[4];
        std::memcpy(b, &v, 4);
        out.insert(out.end(), b, b + 4);
    };
    const std::string header = header_text(model);
    put_u32(kModelFormatVersion);
    put_u32(static_cast<uint32_t>(header.size()));
    out.insert(out.end(), header.begin(), header.end());
    out.resize(align(out.size()), 0);
    for (const ModelLevel& l : model.levels) {
        if (model.precision == Precision::fp32) {
            const auto* p = reinterpret_cast<const char*>(l.planes.data());
            out.insert(out.end(), p, p + l.planes.size() * sizeof(float));
        } else {
            for (float v : l.planes) {
                const uint16_t bits = Imath::half(v).bits();
                const auto* p = reinterpret_cast<const char*>(&bits);
                out.insert(out.end(), p, p + 2);
            }
        }
        out.resize(align(out.size()), 0);
    }
    const uint64_t checksum = XXH3_64bits(out.data(), out.size());
    const auto* c = reinterpret_cast<const char*>(&checksum);
    out.insert(out.end(), c, c + 8);

    write_file_durably(file, std::string_view(out.data(), out.size()));
}

ModelFile read_model(const fs::path& file) {
    const std::string where = file.string();
    std::ifstream f(file, std::ios::binary);
    require(f.good(), where, ": cannot open");
    const std::vector<char> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    require(bytes.size() >= 24, where, ": truncated (", bytes.size(), " bytes is less than a header)");
    require(std::memcmp(bytes.data(), kMagic, 8) == 0, where, ": not an SRBF model file (bad magic)");
    uint32_t version = 0, header_length = 0;
    std::memcpy(&version, bytes.data() + 8, 4);
    std::memcpy(&header_length, bytes.data() + 12, 4);
    require(version == kModelFormatVersion, where, ": format version ", version, " is not supported (this build reads ",
            kModelFormatVersion, ")");
    require(16 + std::size_t{header_length} + 8 <= bytes.size(), where, ": truncated (the header says ", header_length,
            " bytes of header)");
    uint64_t stored = 0;
    std::memcpy(&stored, bytes.data() + bytes.size() - 8, 8);
    ModelFile m;
    json h;
    try {
        h = json::parse(bytes.begin() + 16, bytes.begin() + 16 + header_length);
        require(h.at("format") == "btf-srbf-model", where, ": header format is not btf-srbf-model");
        m.shape.lobes = h.at("lobes").get<uint32_t>();
        m.shape.modes = h.at("modes").get<uint32_t>();
        const auto reparam = parse_reparam(h.at("reparam").get<std::string>());
        require(reparam.has_value(), where, ": unknown reparam ", h.at("reparam").dump());
        m.shape.reparam = *reparam;
        const auto precision = parse_precision(h.at("precision").get<std::string>());
        require(precision.has_value(), where, ": unknown precision ", h.at("precision").dump());
        m.precision = *precision;
        m.color = h.at("color").get<std::string>();
        m.first_level = h.at("first_level").get<uint32_t>();
        m.source_name = h.at("source").at("name").get<std::string>();
        m.source_key = h.at("source").at("key").get<std::string>();
        m.software = h.value("software", std::string());  // optional: files written before it was recorded
        m.fit = h.at("fit");
        try {
            m.shape.validate();
        } catch (const Error& e) {
            fail(where, ": ", e.what());
        }
        require(h.at("planes").get<std::size_t>() == model_plane_count(m.shape), where, ": header says ",
                h.at("planes").dump(), " planes, ", m.shape.describe(), " has ", model_plane_count(m.shape));
        for (const auto& l : h.at("levels")) {
            ModelLevel level;
            level.width = l.at("width").get<uint32_t>();
            level.height = l.at("height").get<uint32_t>();
            level.rms = l.at("rms").get<double>();
            m.levels.push_back(std::move(level));
        }
    } catch (const json::exception& e) {
        fail(where, ": malformed header (", e.what(), ")");
    }
    require(!m.levels.empty(), where, ": the model has no levels");
    std::size_t offset = align(16 + std::size_t{header_length});
    const std::size_t bpv = bytes_per_value(m.precision);
    for (std::size_t l = 0; l < m.levels.size(); ++l) {
        ModelLevel& level = m.levels[l];
        require(level.width > 0 && level.height > 0 && level.width <= 65536 && level.height <= 65536, where, ": level ", l,
                " size ", level.width, "x", level.height, " is not plausible");
        const std::size_t n = level_values(m.shape, level);
        require(offset + n * bpv + 8 <= bytes.size(), where, ": truncated in level ", l, " (", bytes.size(),
                " bytes, the header describes more)");
        level.planes.resize(n);
        if (m.precision == Precision::fp32) {
            std::memcpy(level.planes.data(), bytes.data() + offset, n * 4);
        } else {
            for (std::size_t i = 0; i < n; ++i) {
                uint16_t bits;
                std::memcpy(&bits, bytes.data() + offset + 2 * i, 2);
                Imath::half h16;
                h16.setBits(bits);
                level.planes[i] = h16;
            }
        }
        offset = align(offset + n * bpv);
    }
    require(offset + 8 == bytes.size(), where, ": ", bytes.size() - offset - 8, " unexpected bytes after the last level");
    require(XXH3_64bits(bytes.data(), bytes.size() - 8) == stored, where, ": checksum mismatch (the file is corrupt)");
    validate(m, where);
    return m;
}

}  // namespace btf
