"""nbgrader configuration of the uuvlib homework (run nbgrader from this directory).

source/<assignment>/*.ipynb   instructor versions (solutions, hidden tests)   -- in git
answer_keys/<assignment>.md   discussion of every task, for the instructor    -- in git, never released
release/, submitted/, autograded/, feedback/, gradebook.db                    -- created by nbgrader, not in git
"""

c = get_config()  # noqa: F821 - provided by nbgrader when it loads this file

c.CourseDirectory.course_id = "uuvlib"
c.CourseDirectory.root = __file__.rsplit("/", 1)[0] if "/" in __file__ else "."

# one notebook per assignment; the student's own files are not graded
c.CourseDirectory.notebook_id = "*"

# autograde: a test cell may simulate 16 vehicles; no cell of these notebooks needs more than a few seconds
c.ExecutePreprocessor.timeout = 300
c.Execute.timeout = 300

# student versions: solutions replaced by this stub, hidden tests removed
c.ClearSolutions.code_stub = {"python": "# YOUR CODE HERE\nraise NotImplementedError()"}
c.ClearHiddenTests.begin_test_delimeter = "BEGIN HIDDEN TESTS"
c.ClearHiddenTests.end_test_delimeter = "END HIDDEN TESTS"
