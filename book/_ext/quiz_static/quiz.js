// The book's quizzes (book/_ext/quiz.py): click or press Enter on a choice to see whether it is
// right and why. Plain DOM code, nothing fetched; works on the static page without a kernel.
document.addEventListener("DOMContentLoaded", function () {
  document.querySelectorAll("div.quiz").forEach(function (quiz) {
    var choices = quiz.querySelectorAll("div.quiz-choice");
    var verdict = quiz.querySelector("p.quiz-verdict");
    verdict.setAttribute("aria-live", "polite");
    choices.forEach(function (choice) {
      function answer() {
        var right = choice.dataset.correct === "true";
        choices.forEach(function (other) {
          other.classList.remove("quiz-chosen", "quiz-right", "quiz-wrong");
          other.setAttribute("aria-pressed", "false");
          other.querySelector("div.quiz-feedback").hidden = true;
        });
        choice.classList.add("quiz-chosen", right ? "quiz-right" : "quiz-wrong");
        choice.setAttribute("aria-pressed", "true");
        choice.querySelector("div.quiz-feedback").hidden = false;
        verdict.textContent = right ? "Correct." : "Not quite: try another answer.";
        verdict.className = "quiz-verdict " + (right ? "quiz-verdict-right" : "quiz-verdict-wrong");
      }
      choice.addEventListener("click", answer);
      choice.addEventListener("keydown", function (event) {
        if (event.key === "Enter" || event.key === " ") {
          event.preventDefault();
          answer();
        }
      });
    });
  });
});
