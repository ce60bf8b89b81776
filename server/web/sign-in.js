// The sign-in page: the token goes to POST /sign-in in a JSON body (never in a URL); the answer sets
// the session cookie, and the application at / takes over.
const form = document.getElementById("sign-in-form");
const error = document.getElementById("sign-in-error");

form.addEventListener("submit", async (event) => {
  event.preventDefault();
  error.hidden = true;
  const token = document.getElementById("token").value.trim();
  let response;
  try {
    response = await fetch("/sign-in", {
      method: "POST",
      headers: { "Content-Type": "application/json" },
      body: JSON.stringify({ token }),
      credentials: "same-origin",
    });
  } catch (e) {
    show(`The server cannot be reached: ${e.message}`);
    return;
  }
  if (response.ok) {
    window.location.replace("/");
    return;
  }
  let message = `Sign-in failed (HTTP ${response.status})`;
  try {
    message = (await response.json()).error.message;
  } catch (e) {
    /* the status says enough */
  }
  show(message);
});

function show(message) {
  error.textContent = message;
  error.hidden = false;
  document.getElementById("token").select();
}
