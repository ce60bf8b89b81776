#!/usr/bin/env python3
"""The dashboard (btf-server's web application, server/web/) in a real browser: headless Chromium
driven by Selenium (Debian's chromium, chromium-driver, python3-selenium) against a real btf-server
on loopback. Signs in (a wrong token is refused with a message), uploads a small dataset by drag and
drop, starts a fit from the generated form, follows its progress to the end, opens the report's
images, compares the WebGL2 preview's pixels with `btf-client render` of the same camera and light,
also through a texture map chosen in the page (btf-texture's; another model's is refused), cancels a second job, signs out (the cookie no longer works). Writes a screenshot of each step.
Exits 0 when every step passed, 1 otherwise; 77 (ctest: skipped) when Chromium or its driver is
not installed."""
import argparse
import base64
import io
import json
import os
import pathlib
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import zipfile

# What the preview may differ from btf-client render by (8-bit values, the scene's pixels): the two
# rasterisers (Chromium's SwiftShader, Mesa's lavapipe) round and derive the level of detail each in
# their own way, and the preview's sRGB/clamping happen on 8 bits alike.
# Measured: mean 0.01/255 on the plane and 0.1/255 on the sphere, 0.003% to 0.03% of pixels beyond
# 12/255 (at the silhouettes, where the two rasterisers cover edge pixels differently).
MEAN_TOLERANCE = 0.5      # mean absolute difference over every pixel and channel, in 1/255
OUTLIER_LEVEL = 12        # a pixel differs visibly beyond this
OUTLIER_FRACTION = 0.002  # share of pixels allowed beyond it (silhouette pixels)


def log(message):
    print(f"dashboard_check: {message}", flush=True)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Failure(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Failure(message)


def wait_for(what, predicate, timeout=60, interval=0.2):
    deadline = time.monotonic() + timeout
    last = None
    while time.monotonic() < deadline:
        try:
            last = predicate()
            if last:
                return last
        except Exception as e:  # the page is changing under the probe
            last = e
        time.sleep(interval)
    raise Failure(f"timed out after {timeout} s waiting for {what} (last: {last!r})")


class Api:
    """The server's API with the bearer token, as a program calls it (for the test's own checks)."""

    def __init__(self, url, token):
        self.url, self.token = url, token

    def call(self, method, path, body=None, headers=None, token=True):
        data = json.dumps(body).encode() if body is not None else None
        request = urllib.request.Request(self.url + path, data=data, method=method)
        if token:
            request.add_header("Authorization", f"Bearer {self.token}")
        if body is not None:
            request.add_header("Content-Type", "application/json")
        for k, v in (headers or {}).items():
            request.add_header(k, v)
        try:
            with urllib.request.urlopen(request, timeout=60) as response:
                return response.status, response.read(), dict(response.headers)
        except urllib.error.HTTPError as e:
            return e.code, e.read(), dict(e.headers)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--server", required=True, help="btf-server")
    parser.add_argument("--client", required=True, help="btf-client (its render of the preview's scene)")
    parser.add_argument("--synth", required=True, help="btf-synth (the dataset)")
    parser.add_argument("--texture", required=True, help="btf-texture (a texture map of the model)")
    parser.add_argument("--screenshots", required=True, type=pathlib.Path, help="folder for the screenshots of each step")
    args = parser.parse_args()
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
        from selenium.webdriver.common.by import By
    except ImportError:
        log("skipped: python3-selenium is not installed (scripts/install-deps.sh installs it)")
        return 77
    chromium = shutil.which("chromium")
    driver_binary = shutil.which("chromedriver") or "/usr/bin/chromedriver"
    if not chromium or not os.path.exists(driver_binary):
        log("skipped: chromium or chromium-driver is not installed (scripts/install-deps.sh installs them)")
        return 77
    from PIL import Image
    import numpy as np

    shots = args.screenshots
    shutil.rmtree(shots, ignore_errors=True)
    shots.mkdir(parents=True)
    work = pathlib.Path(tempfile.mkdtemp(prefix="btf-dashboard-"))
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    server_log = open(work / "server.log", "w")
    server = subprocess.Popen([args.server, "--data-dir", str(work / "data"), "--listen", f"127.0.0.1:{port}"],
                              stdout=server_log, stderr=subprocess.STDOUT)
    driver = None
    step = [0]

    def shot(name):
        step[0] += 1
        path = shots / f"{step[0]:02d}-{name}.png"
        driver.save_screenshot(str(path))
        log(f"screenshot {path.name}")

    try:
        token_file = work / "data" / "token"
        wait_for("the server's health", lambda: token_file.exists() and urllib.request.urlopen(url + "/health", timeout=2).status == 200, 120)
        token = token_file.read_text().strip()
        api = Api(url, token)

        # A small dataset: btf-synth's weave, 8 x 8 texels, the 81 x 81 Bonn directions, zipped.
        subprocess.run([args.synth, "--preset", "weave", "--size", "8", "-o", str(work / "weave")], check=True, capture_output=True)
        archive = work / "weave.zip"
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_STORED) as z:
            for f in sorted((work / "weave").rglob("*")):
                if f.is_file():
                    z.write(f, f.relative_to(work).as_posix())

        options = webdriver.ChromeOptions()
        for a in ["--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                  "--window-size=1280,1100", "--force-device-scale-factor=1"]:
            options.add_argument(a)
        options.binary_location = chromium
        driver = webdriver.Chrome(service=Service(driver_binary), options=options)
        driver.set_script_timeout(120)
        find = lambda css: driver.find_element(By.CSS_SELECTOR, css)

        # 1. No session: the application redirects to the sign-in page.
        driver.get(url + "/")
        wait_for("the sign-in page", lambda: driver.current_url.endswith("/sign-in"))
        shot("sign-in")
        # 2. A wrong token is refused with a message.
        find("#token").send_keys("not-the-token")
        find("#sign-in-button").click()
        message = wait_for("the refusal", lambda: find("#sign-in-error").is_displayed() and find("#sign-in-error").text)
        check("wrong" in message, f"the wrong token's message says {message!r}")
        check(driver.get_cookie("btf_session") is None, "a wrong token got a session cookie")
        shot("wrong-token")
        # 3. The right token: the jobs page.
        find("#token").clear()
        find("#token").send_keys(token)
        find("#sign-in-button").click()
        wait_for("the jobs page", lambda: driver.current_url.rstrip("/#") == url and find("#no-jobs").is_displayed())
        cookie = driver.get_cookie("btf_session")
        check(cookie and cookie["httpOnly"] and cookie.get("sameSite") == "Strict" and cookie["path"] == "/",
              f"the session cookie's flags: {cookie}")
        check(driver.execute_script("return document.cookie").find("btf_session") < 0, "the page's script can read the session cookie")
        check(token not in driver.current_url, "the token is in the URL")
        shot("jobs-empty")

        # 4. A new fit: the dataset dropped on the drop zone, the form filled, submitted.
        find("#nav-new").click()
        wait_for("the fit form", lambda: find("#option-lobes"))
        help_text = find("#option-lobes").find_element(By.XPATH, "..").text
        check("1..64" in help_text, f"the lobes option's help lacks its range: {help_text!r}")
        # A file in the browser's hands (an input of the test's own), dropped as a user drops one.
        driver.execute_script("const i = document.createElement('input'); i.type = 'file'; i.id = 'test-file'; i.hidden = true; document.body.append(i);")
        find("#test-file").send_keys(str(archive))
        driver.execute_script("""
            const file = document.getElementById('test-file').files[0];
            const data = new DataTransfer(); data.items.add(file);
            const zone = document.getElementById('drop-zone');
            zone.dispatchEvent(new DragEvent('dragover', {dataTransfer: data, bubbles: true, cancelable: true}));
            zone.dispatchEvent(new DragEvent('drop', {dataTransfer: data, bubbles: true, cancelable: true}));""")
        wait_for("the upload", lambda: "Dataset:" in find("#chosen-dataset").text, 120)
        check(float(find("#upload-progress").get_attribute("value")) == 1.0, "the upload bar did not reach its end")
        check("8×8" in find("#chosen-dataset").text, f"the dataset's summary: {find('#chosen-dataset').text!r}")
        # A value out of range is refused by the server with its own words, then the real values.
        find("#option-lobes").send_keys("99")
        find("#submit-fit").click()
        refusal = wait_for("the refusal of lobes 99", lambda: find("#submit-error").is_displayed() and find("#submit-error").text)
        check("lobes" in refusal, f"the refusal of lobes = 99 says {refusal!r}")
        find("#option-lobes").clear()
        for key, value in {"lobes": 3, "modes": 2, "iterations": 3, "coarsest_iterations": 40, "subsample_iterations": 0}.items():
            find(f"#option-{key}").send_keys(str(value))
        shot("new-fit")
        find("#submit-fit").click()
        job_id = wait_for("the job's page", lambda: "#/jobs/" in driver.current_url and driver.current_url.split("#/jobs/")[1])
        log(f"job {job_id}")

        # 5. Its progress advances, live, to the end.
        seen = []
        def progress_seen():
            # One snapshot of the page (three separate reads straddled a re-render once: a bar of the
            # store's stage beside the fit's first line).
            state, value, text = driver.execute_script("""
                return [document.querySelector('#job-status .badge').dataset.state,
                        Number(document.querySelector('#job-status progress').value),
                        document.getElementById('job-progress-text').textContent];""")
            if not seen or seen[-1] != (state, value, text):
                seen.append((state, value, text))
            if state == "running" and text.startswith("level ") and not any(s[2].startswith("level ") for s in seen[:-1]):
                shot("job-running")  # the first sight of the fit itself
            return state in ("succeeded", "failed", "cancelled") and state
        final = wait_for("the job's end", progress_seen, 600, 0.1)
        log(f"progress seen: {len(seen)} states, e.g. {seen[:3]} ... {seen[-1]}")
        check(final == "succeeded", f"the job ended {final}: {find('#job-status').text}")
        # Each stage's bar advances from 0 to 1 (the level store's build, then the fit's levels).
        for stage in ("building the level store", "level "):
            fractions = [s[1] for s in seen if s[0] == "running" and s[2].startswith(stage)]
            check(fractions == sorted(fractions), f"the progress of '{stage}' went back: {seen}")
        check(len(set(seen)) >= 3, f"the progress did not advance: {seen}")

        # 6. The report: its table and images, loaded with the session cookie.
        wait_for("the report's images", lambda: len(driver.find_elements(By.CSS_SELECTOR, "img.report-image")) >= 3)
        wait_for("every image loaded", lambda: driver.execute_script(
            "return [...document.querySelectorAll('img.report-image, #convergence')].every(i => i.complete && i.naturalWidth > 0)"), 30)
        rows = driver.find_elements(By.CSS_SELECTOR, "#levels tbody tr")
        check(len(rows) >= 3, f"the levels table has {len(rows)} rows")
        shot("job-report")

        # 7. The preview renders the model: its pixels against btf-client render of the same scene.
        wait_for("the preview", lambda: find("#preview").get_attribute("data-ready") in ("true", "failed"), 120)
        check(find("#preview").get_attribute("data-ready") == "true", f"the preview failed: {find('#preview-status').text}")
        driver.execute_script("document.getElementById('preview').scrollIntoView()")
        shot("preview")
        status, model_bytes, _ = api.call("GET", f"/v1/jobs/{job_id}/model")
        check(status == 200, f"the model download answered {status}")
        (work / "model.btfm").write_bytes(model_bytes)
        # The fit's choice of filter (this model's records one), then each filter chosen in the page.
        comparisons = [("plane", {"camera": (45, 270), "light": (40, 315)}, ""), ("plane", {"camera": (20, 200), "light": (60, 30)}, ""),
                       ("sphere", {"camera": (45, 270), "light": (40, 315)}, ""), ("plane", {"camera": (45, 270), "light": (40, 315)}, "texels"),
                       ("sphere", {"camera": (60, 300), "light": (30, 200)}, "parameters"),
                       # tiled 16 times: the far texels are minified, between mip levels (lod > 0)
                       ("plane", {"camera": (70, 270), "light": (40, 315), "tiling": 16}, "texels")]
        worst = {}

        def compare_with_render(mesh, scene, render_args=()):
            """The preview's pixels of `scene` against btf-client render of the same (with render_args)."""
            data_url = driver.execute_script(f"""
                const p = window.btfPreview; p.scene.showLight = false; p.scene.mesh = '{mesh}';
                p.scene.camera.theta = {scene['camera'][0]}; p.scene.camera.phi = {scene['camera'][1]};
                p.scene.light.theta = {scene['light'][0]}; p.scene.light.phi = {scene['light'][1]}; p.scene.tiling = {scene.get('tiling', 1)};
                p.render(); return document.getElementById('preview').toDataURL('image/png');""")
            preview = np.asarray(Image.open(io.BytesIO(base64.b64decode(data_url.split(",", 1)[1]))).convert("RGB"), dtype=np.int16)
            filter_name = find("#preview").get_attribute("data-filter")
            label = f"{mesh}-{filter_name}-{len(worst)}" + ("-mapped" if render_args else "")
            reference_file = work / f"reference-{label}.png"
            subprocess.run([args.client, "render", str(work / "model.btfm"), "--mesh", mesh, "--size", "512x512", "--no-light-sphere",
                            "--view", f"{scene['camera'][0]},{scene['camera'][1]}", "--light", f"{scene['light'][0]},{scene['light'][1]}", "--repeat", str(scene.get("tiling", 1)),
                            "--filter", filter_name, *render_args, "-o", str(reference_file)], check=True, capture_output=True)
            reference = np.asarray(Image.open(reference_file).convert("RGB"), dtype=np.int16)
            check(preview.shape == reference.shape, f"the preview is {preview.shape}, the render {reference.shape}")
            difference = np.abs(preview - reference)
            mean, outliers = float(difference.mean()), float((difference.max(axis=2) > OUTLIER_LEVEL).mean())
            lit = float((reference.max(axis=2) > 8).mean())
            log(f"preview vs btf-client render, {label} {scene}: mean |diff| {mean:.3f}/255, "
                f"{100 * outliers:.3f}% of pixels beyond {OUTLIER_LEVEL}/255, largest {int(difference.max())}; {100 * lit:.1f}% of the image lit")
            Image.fromarray(np.concatenate([preview, reference, np.minimum(difference * 8, 255)], axis=1).astype(np.uint8)).save(
                shots / f"preview-vs-render-{label}.png")
            check(lit > 0.1, f"the render of {mesh} is nearly black: nothing to compare")
            check(mean <= MEAN_TOLERANCE and outliers <= OUTLIER_FRACTION,
                  f"the preview of {label} differs from btf-client render: mean {mean:.3f} (at most {MEAN_TOLERANCE}), "
                  f"{100 * outliers:.3f}% beyond {OUTLIER_LEVEL} (at most {100 * OUTLIER_FRACTION}%)")
            worst[label] = (round(mean, 4), round(outliers, 6))
            return preview

        for mesh, scene, chosen_filter in comparisons:
            if chosen_filter:
                driver.execute_script(f"""const s = document.getElementById('preview-filter'); s.value = '{chosen_filter}';
                                         s.dispatchEvent(new Event('change'));""")
                wait_for(f"the preview with the {chosen_filter} filter", lambda: find("#preview").get_attribute("data-ready") == "true" and
                         find("#preview").get_attribute("data-filter") == chosen_filter, 60)
            compare_with_render(mesh, scene)

        # 7b. Through a texture map (btf-texture's) chosen in the page: what btf-client render --texture-map
        # shows, magnified and minified; another model's map is refused with the server's message; "no map"
        # shows the model repeated again.
        texture_map = work / "map.exr"
        subprocess.run([args.texture, str(work / "model.btfm"), "--size", "24x20", "-o", str(texture_map)], check=True, capture_output=True)
        find("#preview-texture-map").send_keys(str(texture_map))
        wait_for("the preview through the map", lambda: find("#preview").get_attribute("data-mapped") in ("true", "failed"), 60)
        check(find("#preview").get_attribute("data-mapped") == "true", f"the map was not shown: {find('#preview-map-status').text}")
        check("24×20 texels" in find("#preview-map-status").text, f"the map's status reads {find('#preview-map-status').text!r}")
        shot("preview-texture-map")
        mapped = compare_with_render("plane", {"camera": (45, 270), "light": (40, 315)}, ("--texture-map", str(texture_map)))
        compare_with_render("plane", {"camera": (70, 270), "light": (40, 315), "tiling": 4}, ("--texture-map", str(texture_map)))
        find("#preview-no-map").click()
        wait_for("the preview without the map", lambda: find("#preview").get_attribute("data-mapped") == "false")
        repeated = compare_with_render("plane", {"camera": (45, 270), "light": (40, 315)})
        check(float(np.abs(mapped - repeated).mean()) > 2, "the map changed nothing in the preview: the comparison cannot tell it")
        other = work / "other-map.exr"
        subprocess.run([args.synth, "--preset", "weave", "--size", "16", "-o", str(work / "weave16")], check=True, capture_output=True)
        subprocess.run([args.texture, str(work / "weave16"), "--size", "16", "-o", str(other)], check=True, capture_output=True)
        find("#preview-texture-map").send_keys(str(other))
        wait_for("the other model's map refused", lambda: find("#preview").get_attribute("data-mapped") == "failed", 60)
        check("not of this 8x8 one" in find("#preview-map-status").text, f"the refusal reads {find('#preview-map-status').text!r}")
        shot("preview-texture-map-refused")

        # 8. The jobs list shows it finished.
        find("#nav-jobs").click()
        wait_for("the job in the list", lambda: find(f"tr[data-job='{job_id}'] .badge").get_attribute("data-state") == "succeeded")
        shot("jobs")

        # 9. A second job, long, cancelled from its page.
        dataset_id = json.loads(api.call("GET", "/v1/datasets")[1])["datasets"][0]["id"]
        status, body, _ = api.call("POST", "/v1/jobs", {"dataset": dataset_id, "options": {"lobes": 3, "iterations": 400, "coarsest_iterations": 3000}})
        check(status == 201, f"the second job answered {status}: {body[:200]}")
        second = json.loads(body)["id"]
        driver.get(f"{url}/#/jobs/{second}")
        wait_for("the cancel button", lambda: find("#cancel-job").is_displayed())
        find("#cancel-job").click()
        wait_for("the job's cancellation", lambda: find("#job-status .badge").get_attribute("data-state") == "cancelled", 120)
        shot("job-cancelled")

        # 10. Sign-out ends the session on the server: the old cookie no longer works.
        old_cookie = driver.get_cookie("btf_session")["value"]
        status, _, _ = api.call("GET", "/v1/jobs", token=False, headers={"Cookie": f"btf_session={old_cookie}"})
        check(status == 200, f"the live session's cookie answered {status}")
        find("#sign-out").click()
        wait_for("the sign-in page after sign-out", lambda: driver.current_url.endswith("/sign-in"))
        shot("signed-out")
        status, _, _ = api.call("GET", "/v1/jobs", token=False, headers={"Cookie": f"btf_session={old_cookie}"})
        check(status == 401, f"the ended session's cookie still answers {status}")
        driver.get(url + "/")
        wait_for("the sign-in page again", lambda: driver.current_url.endswith("/sign-in"))
        log(f"passed: every step; preview differences {worst}")
        return 0
    except Failure as e:
        log(f"FAILED: {e}")
        if driver:
            shot("failure")
            for entry in driver.get_log("browser") if hasattr(driver, "get_log") else []:
                log(f"browser console: {entry}")
        server_log.flush()
        log("server log (end):\n" + (work / "server.log").read_text()[-3000:])
        return 1
    finally:
        if driver:
            driver.quit()
        server.terminate()
        try:
            server.wait(timeout=60)
        except subprocess.TimeoutExpired:
            server.kill()
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
