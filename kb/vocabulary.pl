:- module(kb_vocabulary,
          [ vocabulary/4,           % ?Name, ?Arity, ?Category, ?Summary
            vocabulary_goal/2,      % +Goal, -Implementation
            compile_body/2,         % +Body, -Compiled
            goal_reads/2,           % +Goal, -Reads:list
            enter_rule/2,           % +RuleId, -Outer
            leave_rule/1,           % +Outer
            rule_stack/1,           % -RuleIds:list
            rules_seen_running/1,   % -RuleIds:list
            note_error_rules/1,     % +Formal
            error_rules/2,          % +Formal, -RuleIds:list
            forget_rules/0,
            enter_user_rule/2,      % +RuleId, -Outer
            leave_user_rule/1,      % +Outer
            failed_user_rule/1,     % +Outer
            meter_rules/1,          % +Stack:list
            meter_off/0,
            user_rule/1,            % ?RuleId
            rule_spent/3,           % ?Account, ?RuleId, ?Inferences
            book_spent/1,           % +Account
            costliest_in_call/1,    % -RuleId
            forget_spent/1,         % +Account
            text_size/2,            % +Term, -Size
            depth_within/2          % +Term, +Max
          ]).
:- dynamic user_rule/1.             % RuleId: a clause a user added (kb_rulebase notes it)
:- thread_local call_spent/2.       % RuleId, the inferences spent in it in this call
:- dynamic rule_spent/3.            % Account, RuleId, the inferences spent in it (a run's)
:- use_module(library(error), [permission_error/3, instantiation_error/1, must_be/2]).
:- use_module(library(lists), [list_to_set/2, numlist/3, append/3, member/2, max_member/2]).
:- use_module(library(apply), [foldl/4]).
:- use_module(library(pairs), [group_pairs_by_key/2]).
:- use_module(library(yall), [(>>)/5]).
:- use_module(settings, [kb_setting/2]).
:- use_module(ops, [op(_, _, _)]).

/** <module> The rule vocabulary: the only predicates user knowledge and queries may call

This is the allow-list. A clause body from a user (of `knowing_that/1`,
`prec/2`, `post/2`, `anticipated/1`, `compound_action/2`,
`robot_command/2`) and every query may be made only of:

  - the control constructs `,` `;` `->` `*->` `\+` `not` `!` `true`
    `fail` `false` `repeat`, and `once/1`, `ignore/1`, `forall/2`, `findall/3,4`,
    `aggregate_all/3` over goals that are themselves made of this
    vocabulary (never a variable: no meta-call of a goal not known
    when the rule is added);
  - the words of word/4 below: the model and knowledge predicates,
    arithmetic and comparison, and a short list of pure predicates on
    terms, lists, atoms, strings and numbers.

Nothing else is callable, whatever module it is in, so there is no way to
reach I/O, the database, flags, global variables, threads, tabling,
coroutining or attributed variables, exception handling (`catch/3`, the
`*cleanup*` family: the limits of kb_sandbox:limited/1 cannot be caught),
term reading or output. compile_body/2 checks a body and turns it into the
body that is stored: each word replaced by its implementation, module and
all, so a stored rule calls exactly what this table names.

Every predicate here does a bounded amount of work in one step: those that
would build a list, an atom or a sorted list of any length in one C call
(length/2, numlist/3, msort/2, atom_concat/3, ...) are replaced by versions
that refuse inputs longer than max_list_length or max_text_length, so a
goal always reaches the next inference, where the time and inference
limits are checked.

    ?- compile_body((holds(arm = F), position(F, P)), B).
    B = (kb_world:holds(arm=F), kb_world:position(F, P)).
    ?- catch(compile_body(shell(ls), _), E, true).
    E = error(permission_error(call, vocabulary, shell(ls)), _).

While a clause added by a user runs, its rule id is on a stack
(enter_rule/2, leave_rule/1, both backtrackable), so that a limit that
cuts a call off can name the rule that was running (rule_stack/1), and
an error one raises can name it too (note_error_rules/1, error_rules/2).
*/

%!  word(?Head, -Implementation, ?Category, ?Summary) is nondet.
%
%   The vocabulary, one clause per predicate: Head as a rule writes it,
%   the goal that runs, its category and what it does. Heads have only
%   variables as arguments.

% The models and the knowledge base.
word(holds(F), kb_world:holds(F), model,
     "F is a fact of the model being reasoned about (CurrentModel in a query).").
word(in_model(W, F), kb_models:in_model(W, F), model,
     "F is a fact of the run's initial, expected or current model (W).").
word(knowing_that(K), kb_rules:knowing_that(K), model,
     "K is known (background knowledge, knowing_that/1 clauses).").
% The world of the run (kb_world).
word(frame(F), kb_world:frame(F), world, "F is a frame the program declares.").
word(position(P, X), kb_world:position(P, X), world, "X is xyz(X,Y,Z) of place P.").
word(normal_place(P, N), kb_world:normal_place(P, N), world,
     "N is P as a frame name or a rounded xyz/3.").
word(dist(A, B, D), kb_world:dist(A, B, D), world, "D is the distance between two places.").
word(value(E, V), kb_world:value(E, V), world,
     "V is the value of E: numbers, setting names, dist(A, B), + - * / abs round min max.").
word(feeder_pitch(D), kb_world:feeder_pitch(D), world, "D is the feeder's pitch, xyz/3.").
word(feeder_slot(P), kb_world:feeder_slot(P), world, "P is at one of the feeder's slots.").
word(feeder_part_size(S), kb_world:feeder_part_size(S), world,
     "S is the declared size of the feeder's parts.").
word(part_size(P, S), kb_world:part_size(P, S), world,
     "S is the declared size of part P (cube2 is a cube).").
word(part_expected_at(P), kb_world:part_expected_at(P), world,
     "A part is expected at feeder slot P (not found empty, nothing held).").
word(part_near(P, X), kb_world:part_near(P, X), world,
     "The part sensor sees an upright part at X near P (nearest first).").
word(part_seen_at(P), kb_world:part_seen_at(P), world, "The part sensor sees a part at P.").
word(approach_point(P, A), kb_world:approach_point(P, A), world,
     "A is approach_height above P.").
word(lift_point(P, U), kb_world:lift_point(P, U), world, "U is P raised to safe_height.").
% Arithmetic and comparison.
word(X is E, system:(X is E), arithmetic, "Evaluates E (integers of at most max_integer_bytes).").
word(A < B, system:(A < B), arithmetic, "Arithmetic comparison.").
word(A > B, system:(A > B), arithmetic, "Arithmetic comparison.").
word(A =< B, system:(A =< B), arithmetic, "Arithmetic comparison.").
word(A >= B, system:(A >= B), arithmetic, "Arithmetic comparison.").
word(A =:= B, system:(A =:= B), arithmetic, "Arithmetic comparison.").
word(A =\= B, system:(A =\= B), arithmetic, "Arithmetic comparison.").
word(succ(A, B), system:succ(A, B), arithmetic, "B is A + 1, naturals.").
word(plus(A, B, C), system:plus(A, B, C), arithmetic, "C is A + B.").
word(between(L, H, X), system:between(L, H, X), arithmetic, "L =< X =< H, integers.").
% Terms.
word(A = B, system:(A = B), term, "Unification.").
word(A \= B, system:(A \= B), term, "Not unifiable.").
word(A == B, system:(A == B), term, "Identical.").
word(A \== B, system:(A \== B), term, "Not identical.").
word(A @< B, system:(A @< B), term, "Standard order of terms.").
word(A @> B, system:(A @> B), term, "Standard order of terms.").
word(A @=< B, system:(A @=< B), term, "Standard order of terms.").
word(A @>= B, system:(A @>= B), term, "Standard order of terms.").
word(compare(O, A, B), system:compare(O, A, B), term, "Standard order of terms.").
word(var(X), system:var(X), term, "Type check.").
word(nonvar(X), system:nonvar(X), term, "Type check.").
word(atom(X), system:atom(X), term, "Type check.").
word(number(X), system:number(X), term, "Type check.").
word(integer(X), system:integer(X), term, "Type check.").
word(float(X), system:float(X), term, "Type check.").
word(atomic(X), system:atomic(X), term, "Type check.").
word(compound(X), system:compound(X), term, "Type check.").
word(callable(X), system:callable(X), term, "Type check.").
word(string(X), system:string(X), term, "Type check.").
word(is_list(X), system:is_list(X), term, "Type check.").
word(ground(X), system:ground(X), term, "Type check.").
word(functor(T, N, A), kb_vocabulary:bounded_functor(T, N, A), term,
     "T has name N and arity A (at most max_list_length).").
word(arg(N, T, A), system:arg(N, T, A), term, "A is argument N of T.").
word(T =.. L, kb_vocabulary:bounded_univ(T, L), term, "T is the list L, name first.").
word(copy_term(A, B), system:copy_term(A, B), term, "B is A with fresh variables.").
% Lists.
word(member(X, L), lists:member(X, L), list, "X is an element of L.").
word(memberchk(X, L), kb_vocabulary:stepwise_memberchk(X, L), list, "The first element of L that is X.").
word(append(A, B, C), lists:append(A, B, C), list, "C is A followed by B.").
word(length(L, N), kb_vocabulary:bounded_length(L, N), list,
     "L has N elements (at most max_list_length).").
word(nth0(I, L, X), lists:nth0(I, L, X), list, "X is element I of L, from 0.").
word(nth1(I, L, X), lists:nth1(I, L, X), list, "X is element I of L, from 1.").
word(last(L, X), lists:last(L, X), list, "X is the last element of L.").
word(reverse(L, R), lists:reverse(L, R), list, "R is L reversed.").
word(msort(L, S), kb_vocabulary:bounded_msort(L, S), list, "S is L sorted, duplicates kept.").
word(sort(L, S), kb_vocabulary:bounded_sort(L, S), list, "S is L sorted, duplicates removed.").
word(sort(K, O, L, S), kb_vocabulary:bounded_sort(K, O, L, S), list,
     "S is L sorted on key K with order O.").
word(list_to_set(L, S), kb_vocabulary:bounded_list_to_set(L, S), list,
     "S is L without duplicates, first ones kept.").
word(sum_list(L, S), lists:sum_list(L, S), list, "S is the sum of the numbers in L.").
word(max_list(L, M), lists:max_list(L, M), list, "M is the largest number in L.").
word(min_list(L, M), lists:min_list(L, M), list, "M is the smallest number in L.").
word(max_member(M, L), lists:max_member(M, L), list, "M is the largest element of L.").
word(min_member(M, L), lists:min_member(M, L), list, "M is the smallest element of L.").
word(numlist(L, H, R), kb_vocabulary:bounded_numlist(L, H, R), list,
     "R is [L, ..., H] (at most max_list_length numbers).").
word(select(X, L, R), lists:select(X, L, R), list, "R is L without one X.").
word(selectchk(X, L, R), lists:selectchk(X, L, R), list, "R is L without its first X.").
word(subtract(A, B, C), kb_vocabulary:stepwise_subtract(A, B, C), list, "C is A without the elements of B.").
word(delete(A, X, C), lists:delete(A, X, C), list, "C is A without the elements unifying with X.").
word(nextto(X, Y, L), lists:nextto(X, Y, L), list, "Y follows X in L.").
word(pairs_keys_values(P, K, V), pairs:pairs_keys_values(P, K, V), list,
     "P is the list of K-V pairs.").
% Atoms, strings and numbers as text.
word(atom_length(A, N), system:atom_length(A, N), text, "A has N characters.").
word(atom_concat(A, B, C), kb_vocabulary:bounded_text(atom_concat, [A, B, C]), text,
     "C is A followed by B (at most max_text_length characters).").
word(sub_atom(A, B, L, F, S), kb_vocabulary:bounded_text(sub_atom, [A, B, L, F, S]), text, "S is a part of A.").
word(atom_chars(A, L), kb_vocabulary:bounded_text(atom_chars, [A, L]), text,
     "L is the characters of A.").
word(atom_codes(A, L), kb_vocabulary:bounded_text(atom_codes, [A, L]), text,
     "L is the character codes of A.").
word(atom_string(A, S), kb_vocabulary:bounded_text(atom_string, [A, S]), text,
     "S is A as a string.").
word(atom_number(A, N), kb_vocabulary:bounded_text(atom_number, [A, N]), text, "A is the text of number N.").
word(char_code(C, N), kb_vocabulary:text_char_code(C, N), text, "N is the code of character C.").
word(upcase_atom(A, U), kb_vocabulary:bounded_text(upcase_atom, [A, U]), text, "U is A in capitals.").
word(downcase_atom(A, L), kb_vocabulary:bounded_text(downcase_atom, [A, L]), text, "L is A in small letters.").
word(atomic_list_concat(L, A), kb_vocabulary:bounded_text(atomic_list_concat, [L, A]), text,
     "A is the texts of L joined.").
word(atomic_list_concat(L, S, A), kb_vocabulary:bounded_text(atomic_list_concat, [L, S, A]), text,
     "A is the texts of L joined by S, or split at S.").
word(string_concat(A, B, C), kb_vocabulary:bounded_text(string_concat, [A, B, C]), text,
     "C is A followed by B.").
word(string_length(S, N), system:string_length(S, N), text, "S has N characters.").
word(sub_string(S, B, L, F, Sub), kb_vocabulary:bounded_text(sub_string, [S, B, L, F, Sub]), text,
     "Sub is a part of S.").
word(string_chars(S, L), kb_vocabulary:bounded_text(string_chars, [S, L]), text,
     "L is the characters of S.").
word(string_codes(S, L), kb_vocabulary:bounded_text(string_codes, [S, L]), text,
     "L is the character codes of S.").
word(string_code(I, S, C), system:string_code(I, S, C), text, "C is the I-th code of S.").
word(split_string(S, Sep, Pad, L), kb_vocabulary:bounded_text(split_string, [S, Sep, Pad, L]), text,
     "L is S split at Sep, each part stripped of Pad.").
word(number_codes(N, L), kb_vocabulary:bounded_text(number_codes, [N, L]), text,
     "L is the text of number N.").
word(number_string(N, S), kb_vocabulary:bounded_text(number_string, [N, S]), text, "S is the text of number N.").

%!  vocabulary(?Name, ?Arity, ?Category, ?Summary) is nondet.
%
%   The words a rule or a query may call, and the control constructs,
%   for documentation (GET /rules/vocabulary and the README).
vocabulary(Name, Arity, Category, Summary) :-
    (   word(Head, _, Category, Summary)
    ;   control(Head, Summary), Category = control
    ),
    functor(Head, Name, Arity).

control((_, _), "A and then B.").
control((_ ; _), "A or B.").
control((_ -> _), "If A then B (with ; an else).").
control((_ *-> _), "Soft-cut: B for every solution of A.").
control(\+ _, "A cannot be proven.").
control(not(_), "A cannot be proven (the paper's not).").
control(!, "Cut: commit to this clause.").
control(true, "Always true.").
control(repeat, "True again on every backtrack.").
control(fail, "Never true.").
control(false, "Never true.").
control(once(_), "The first solution of A.").
control(ignore(_), "A once if it can, else true.").
control(forall(_, _), "For every solution of A, B holds.").
control(findall(_, _, _), "All solutions.").
control(findall(_, _, _, _), "All solutions, as a difference list.").
control(aggregate_all(_, _, _), "count, sum(E), max(E), min(E), max(E, W), min(E, W), bag(E), set(E) over all solutions.").

%!  vocabulary_goal(+Goal, -Implementation) is semidet.
%
%   Goal is a word of the vocabulary (not a control construct), and
%   Implementation is the goal that runs for it.
vocabulary_goal(Goal, Impl) :-
    callable(Goal),
    word(Goal, Impl, _, _), !.

%!  compile_body(+Body, -Compiled) is det.
%
%   Compiled is Body with every word replaced by its implementation.
%
%   @error permission_error(call, vocabulary, Goal) for the first goal
%   that is not in the vocabulary (module-qualified goals included);
%   instantiation_error in context vocabulary(Body) when a goal is a
%   variable (a call of a goal not known when the rule is added).
compile_body(G, _) :-
    var(G), !,
    throw(error(instantiation_error, vocabulary(G))).
compile_body((A, B), (CA, CB)) :- !, compile_body(A, CA), compile_body(B, CB).
compile_body((A ; B), (CA ; CB)) :- !, compile_body(A, CA), compile_body(B, CB).
compile_body((A -> B), (CA -> CB)) :- !, compile_body(A, CA), compile_body(B, CB).
compile_body((A *-> B), (CA *-> CB)) :- !, compile_body(A, CA), compile_body(B, CB).
compile_body(\+ A, \+ CA) :- !, compile_body(A, CA).
compile_body(not(A), \+ CA) :- !, compile_body(A, CA).
compile_body(!, !) :- !.
compile_body(true, true) :- !.
compile_body(repeat, repeat) :- !.
compile_body(fail, fail) :- !.
compile_body(false, fail) :- !.
compile_body(once(A), once(CA)) :- !, compile_body(A, CA).
compile_body(ignore(A), ignore(CA)) :- !, compile_body(A, CA).
compile_body(forall(A, B), forall(CA, CB)) :- !, compile_body(A, CA), compile_body(B, CB).
compile_body(findall(T, G, L), findall(T, CG, L)) :- !, compile_body(G, CG).
compile_body(findall(T, G, L, R), findall(T, CG, L, R)) :- !, compile_body(G, CG).
compile_body(aggregate_all(Spec, G, R), aggregate_all(Spec, CG, R)) :- !,
    aggregate_spec(Spec),
    compile_body(G, CG).
compile_body(G, Impl) :-
    vocabulary_goal(G, Impl), !.
compile_body(G, _) :-
    permission_error(call, vocabulary, G).

aggregate_spec(Spec) :-
    (   var(Spec) -> instantiation_error(Spec) ; true ),
    (   memberchk(Spec, [count, sum(_), max(_), min(_), bag(_), set(_), max(_, _), min(_, _)])
    ->  true
    ;   permission_error(call, vocabulary, aggregate_all(Spec, '...', '...'))
    ).

%!  goal_reads(+Compiled, -Reads:list) is det.
%
%   What a compiled body reads of the model being reasoned about, as
%   pos(Fact) and neg(Fact) (read under negation, or as a whole: findall
%   and forall need every fact there is); knowing_that(K) items stand for
%   the knowledge K (kb_rulebase follows them). Used to order sensor rules
%   in strata.
goal_reads(G, Reads) :-
    phrase(reads(G, pos), Reads).

reads(G, _) --> { var(G) }, !.
reads((A, B), S) --> !, reads(A, S), reads(B, S).
reads((A ; B), S) --> !, reads(A, S), reads(B, S).
reads((A -> B), S) --> !, { negated(S, N) }, reads(A, N), reads(B, S).
reads((A *-> B), S) --> !, { negated(S, N) }, reads(A, N), reads(B, S).   % A may fail: its else
reads(\+ A, S) --> !, { negated(S, N) }, reads(A, N).
reads(once(A), S) --> !, reads(A, S).
reads(ignore(A), S) --> !, { negated(S, N) }, reads(A, N).
reads(forall(A, B), S) --> !, { negated(S, N) }, reads(A, N), reads(B, N).
reads(findall(_, G, _), S) --> !, { negated(S, N) }, reads(G, N).
reads(findall(_, G, _, _), S) --> !, { negated(S, N) }, reads(G, N).
reads(aggregate_all(_, G, _), S) --> !, { negated(S, N) }, reads(G, N).
reads(kb_world:holds(F), S) --> !, read_fact(S, F).
reads(kb_rules:knowing_that(K), S) --> !, [knowing_that(S, K)].
reads(kb_world:G, S) --> { world_reads(G, Fs) }, !, read_facts(Fs, S).
reads(_, _) --> [].

read_fact(pos, F) --> [pos(F)].
read_fact(neg, F) --> [neg(F)].

read_facts([], _) --> [].
read_facts([not(F)|Fs], S) --> !, { negated(S, N) }, read_fact(N, F), read_facts(Fs, S).
read_facts([F|Fs], S) --> read_fact(S, F), read_facts(Fs, S).

negated(_, neg).

% What the world predicates that look at the model read of it.
world_reads(part_expected_at(_), [grasp_missed_at = _, not(object_held)]).
world_reads(part_near(_, _), [not(part_seen(_, _))]).     % nearest first: all of them
world_reads(part_seen_at(_), [part_seen(_, _)]).

% ---------------------------------------------------------------------
% Which user rule is running (for the limits to name it)
% ---------------------------------------------------------------------

%!  enter_rule(+RuleId, -Outer) is det.
%
%   The clause of RuleId starts: it goes on top of the rule stack (a
%   backtrackable global variable, so the stack is right after failure
%   and on backtracking into the clause). Outer is the stack before.
enter_rule(Id, Outer) :-
    (   nb_current(reprise_rule_stack, Outer) -> true ; Outer = [] ),
    b_setval(reprise_rule_stack, [Id|Outer]),
    (   Outer = [Id|_]                  % the same rule again, deeper: what names it stays
    ->  true
    ;   nb_setval(reprise_last_rule, Id),
        innermost([Id|Outer], 8, Top),
        nb_setval(reprise_rules_seen, Top)
    ).

%!  leave_rule(+Outer) is det.
%
%   The clause ended: the stack is Outer again.
leave_rule(Outer) :-
    b_setval(reprise_rule_stack, Outer),
    (   Outer = [Id|_], nb_current(reprise_rules_seen, [Id|_])
    ->  true                            % back in the same rule, less deep
    ;   innermost(Outer, 8, Top),
        nb_setval(reprise_rules_seen, Top)
    ).

%!  rule_stack(-RuleIds:list) is det.
%
%   The ids of the rules running now, innermost first, and last the rule
%   that was entered last (a limit may strike just after a rule's last
%   step failed, when the stack no longer holds it).
rule_stack(Ids) :-
    (   nb_current(reprise_rule_stack, Ids0), is_list(Ids0) -> true ; Ids0 = [] ),
    innermost(Ids0, 8, Top),    % a rule recursing a million deep is a million entries
    (   nb_current(reprise_last_rule, Last), atom(Last) -> append(Top, [Last], Ids) ; Ids = Top ).

innermost([], _, []) :- !.
innermost(_, 0, []) :- !.
innermost([Id|Ids], N, [Id|Top]) :- N1 is N - 1, innermost(Ids, N1, Top).

%!  rules_seen_running(-RuleIds:list) is det.
%
%   The innermost rules running as last seen entering or leaving, then the
%   rule entered last: a copy of the stack that backtracking and exceptions
%   do not unwind (for a stack overflow, named once the stacks are free).
rules_seen_running(Ids) :-
    (   nb_current(reprise_rules_seen, Seen), is_list(Seen) -> true ; Seen = [] ),
    (   nb_current(reprise_last_rule, Last), atom(Last) -> append(Seen, [Last], Ids) ; Ids = Seen ).

%!  note_error_rules(+Formal) is det.
%
%   An error(Formal, _) is being thrown: when rules are running, note which
%   (innermost first) and a small key of Formal, so that the error can name
%   them once the stack has unwound (error_rules/2). An error thrown with no
%   rule running notes nothing: it may be one rethrown on its way out.
note_error_rules(Formal) :-
    (   nb_current(reprise_rule_stack, Stack), Stack = [_|_]
    ->  innermost(Stack, 8, Top),
        error_key(Formal, Key),
        nb_setval(reprise_error_rules, thrown(Key, Top))
    ;   true
    ).

%!  error_rules(+Formal, -RuleIds:list) is semidet.
%
%   The rules running when error(Formal, _) was thrown, innermost first.
error_rules(Formal, Rules) :-
    nb_current(reprise_error_rules, thrown(Key, Rules)),
    error_key(Formal, Key).

% Formal's name and, for each argument, its name and arity (or the atomic
% value itself): enough to tell errors apart, small to copy.
error_key(Formal, Key) :-
    (   compound(Formal)
    ->  compound_name_arguments(Formal, Name, Args),
        maplist(argument_key, Args, Keys),
        compound_name_arguments(Key, Name, Keys)
    ;   Key = Formal
    ).

argument_key(A, K) :-
    (   var(A) -> K = '_'
    ;   ( atom(A) ; string(A) ), atom_length(A, L), L > 64 -> K = text(L)   % not copied
    ;   atomic(A) -> K = A
    ;   functor(A, N, Ar), K = N/Ar
    ).

%!  forget_rules is det.
%
%   A call starts: no rule has run, no text was made, nothing is metered.
forget_rules :-
    b_setval(reprise_rule_stack, []),
    nb_setval(reprise_last_rule, none),
    nb_setval(reprise_rules_seen, []),
    nb_setval(reprise_error_rules, none),
    nb_setval(reprise_text_made, 0),
    nb_setval(reprise_meter, meter(none, 0)),
    retractall(call_spent(_, _)).

% ---------------------------------------------------------------------
% What each user rule costs (for a run's budget to name the rules that took it)
% ---------------------------------------------------------------------

%   The meter charges the inferences of a call to the innermost added rule
%   running (call_spent/2, in the engine the call runs in); as the call ends
%   they are booked to the account it was made for, a run (rule_spent/3,
%   kept until forget_spent/1; an engine may serve other threads between
%   calls, so nothing is kept in it from one call to the next). The built-in
%   knowledge is not
%   metered: it costs nothing to follow. The meter moves when an added
%   clause starts and ends (enter_user_rule/2, leave_user_rule/1, which its
%   stored body calls) and where sensor and recovery rules are applied
%   (meter_rules/1); a rule that fails leaves the meter on it until the
%   next of those, a few inferences of whoever comes next at most.

%!  enter_user_rule(+RuleId, -Outer) is det.
enter_user_rule(Id, Outer) :-
    enter_rule(Id, Outer),
    meter_to(Id).

%!  leave_user_rule(+Outer) is det.
leave_user_rule(Outer) :-
    leave_rule(Outer),
    (   Outer = [Id|_], nb_current(reprise_meter, meter(Id, _))
    ->  true                            % back in the rule being metered
    ;   meter_rules(Outer)
    ).

%!  failed_user_rule(+Outer) is failure.
%
%   The clause has no more answers: the meter goes back to the rule it was
%   called from, and the clause fails.
failed_user_rule(Outer) :-
    meter_rules(Outer),
    fail.

%!  meter_rules(+Stack:list) is det.
%
%   From now on the inferences go to the innermost added rule of Stack (rule
%   ids, innermost first), or to none.
meter_rules(Stack) :-
    (   member(Id, Stack), user_rule(Id) -> meter_to(Id) ; meter_to(none) ), !.

%!  meter_off is det.
%
%   What has run is charged; nothing more is metered (the call ends).
meter_off :-
    meter_to(none).

meter_to(To) :-
    (   nb_current(reprise_meter, meter(At, Since))
    ->  (   At == To
        ->  true
        ;   statistics(inferences, Now),
            charge(At, Now - Since),
            nb_setval(reprise_meter, meter(To, Now))
        )
    ;   statistics(inferences, Now),
        nb_setval(reprise_meter, meter(To, Now))
    ).

charge(none, _) :- !.
charge(Id, N) :-
    (   retract(call_spent(Id, N0)) -> N1 is N0 + N ; N1 is N ),
    assertz(call_spent(Id, N1)).

%!  book_spent(+Account) is det.
%
%   The call ends: what its rules cost goes to Account (`none`: to nobody).
book_spent(Account) :-
    (   call_spent(_, _)
    ->  forall(retract(call_spent(Id, N)),
               (   Account == none
               ->  true
               ;   (   retract(rule_spent(Account, Id, N0)) -> N1 is N0 + N ; N1 = N ),
                   assertz(rule_spent(Account, Id, N1))
               ))
    ;   true
    ).

%!  costliest_in_call(-RuleId) is semidet.
%
%   RuleId is the costliest clause, in this call so far, of the added text
%   that has cost it the most (its clauses together); fails when no added
%   rule has cost anything.
costliest_in_call(Id) :-
    findall(Origin-(N-I),
            ( call_spent(I, N), N > 0, kb_rulebase:rule_record(I, _, _, Origin, _) ),
            Pairs),
    Pairs \== [],
    msort(Pairs, Sorted),
    group_pairs_by_key(Sorted, ByText),
    findall(Sum-Top,
            ( member(_-Costs, ByText), sum_costs(Costs, 0, Sum),
              max_member(_-Top, Costs) ),
            Totals),
    max_member(_-Id, Totals).

sum_costs([], S, S).
sum_costs([N-_|T], S0, S) :- S1 is S0 + N, sum_costs(T, S1, S).

%!  forget_spent(+Account) is det.
%
%   A run starts (or ends): no rule has cost it anything.
forget_spent(Account) :-
    retractall(rule_spent(Account, _, _)).

% ---------------------------------------------------------------------
% Bounded versions of the predicates that build in one step
% ---------------------------------------------------------------------

max_list_length(N) :- kb_setting(max_list_length, N).
max_text_length(N) :- kb_setting(max_text_length, N).

% Setting is max_list_length or max_text_length; Limit its value.
too_long(Setting, Limit) :-
    throw(error(resource_error(Setting), bounded(Limit))).

check_count(N, Setting) :-
    (   integer(N), kb_setting(Setting, Max), N > Max
    ->  too_long(Setting, Max)
    ;   true
    ).

% The length of a list, or of its proper part; fails for a partial list.
list_length(L, N) :-
    '$skip_list'(N, L, Tail),
    Tail == [].

check_list(L) :-
    (   '$skip_list'(N, L, _), max_list_length(Max), N > Max
    ->  too_long(max_list_length, Max)
    ;   true
    ).

bounded_length(L, N) :-
    check_count(N, max_list_length),
    length(L, N).

bounded_numlist(L, H, R) :-
    must_be(integer, L),
    must_be(integer, H),
    Count is H - L + 1,
    check_count(Count, max_list_length),
    numlist(L, H, R).

bounded_functor(T, N, A) :-
    check_count(A, max_list_length),
    not_a_sensor_number(N),
    functor(T, N, A).

bounded_univ(T, L) :-
    (   nonvar(L) -> check_list(L), ( L = [N|_] -> not_a_sensor_number(N) ; true ) ; true ),
    T =.. L.

% '$v'/N stands for a sensor's number inside the monitor (kb/watch.pl): no rule
% writes it (kb_rulebase), and none makes it.
not_a_sensor_number(N) :-
    (   N == '$v'
    ->  domain_error(rule_without_reserved_terms,
                     "'$v'/N stands for a sensor's number inside the monitor (kb/watch.pl): no rule may make it")
    ;   true
    ).

% Sorting compares elements in C: the list's length bounds the number of
% comparisons, the size of its elements (shared parts counted each time
% they occur) what each costs.
bounded_msort(L, S) :- check_sort(L), msort(L, S).
bounded_sort(L, S) :- check_sort(L), sort(L, S).
bounded_sort(K, O, L, S) :- check_sort(L), sort(K, O, L, S).
bounded_list_to_set(L, S) :- check_sort(L), list_to_set(L, S).

check_sort(L) :-
    check_list(L),
    kb_setting(max_sort_size, Max),
    (   flat_size(L, 0, Size) -> Size =< Max   % numbers, names and pairs of them
    ;   term_size_within(L, Max)
    ->  true
    ;   too_long(max_sort_size, Max)
    ).

% The size of a list of numbers, atoms and Key-Value pairs of them, as
% term_size_within/2 counts it (3 for each cell and each pair, 1 and its
% length for each atom): what most sorts sort (distances to places).
flat_size([], S0, S) :- S is S0 + 1.
flat_size([E|Es], S0, S) :-
    (   E = K-V -> atomic_size(K, SK), atomic_size(V, SV), S1 is S0 + 8 + SK + SV
    ;   atomic_size(E, SE), S1 is S0 + 4 + SE
    ),
    flat_size(Es, S1, S).

atomic_size(X, 0) :- float(X), !.
atomic_size(X, N) :- integer(X), !, N is msb(abs(X) + 1) // 3.
atomic_size(X, N) :- atom(X), atom_length(X, N).

% Term has at most Max nodes and characters of text, shared parts counted
% as often as they occur (so a term with shared parts is as large as the
% tree it stands for): what comparing it costs at most.
term_size_within(Term, Max) :-
    size_left(Term, Max, Left),
    Left >= 0.

size_left(_, Left, Left) :- Left < 0, !.
size_left(T, Left0, Left) :- var(T), !, Left is Left0 - 1.
size_left(T, Left0, Left) :- float(T), !, Left is Left0 - 1.      % one word, however printed
size_left(T, Left0, Left) :- integer(T), !, Left is Left0 - 1 - msb(abs(T) + 1) // 3.  % >= digits
size_left(T, Left0, Left) :- atomic(T), !, atom_length(T, N), Left is Left0 - 1 - N.
size_left(T, Left0, Left) :-
    compound_name_arity(T, _, A),
    Left1 is Left0 - 1 - A,
    size_args(1, A, T, Left1, Left).

size_args(I, A, _, Left, Left) :- ( I > A ; Left < 0 ), !.
size_args(I, A, T, Left0, Left) :-
    arg(I, T, X),
    size_left(X, Left0, Left1),
    I1 is I + 1,
    size_args(I1, A, T, Left1, Left).

%!  depth_within(+Term, +Max) is semidet.
%
%   Term is nested at most Max deep (the elements of a list one deeper than
%   the list, however long it is). A term deeper than that is refused where
%   a rule makes a fact of it: SWI-Prolog's C code (assert, printing) goes
%   into such a term recursively, and a C stack has no limit to catch.
depth_within(T, _) :- \+ compound(T), !.
depth_within(_, 0) :- !, fail.
depth_within(T, D) :-
    D1 is D - 1,
    (   T = [_|_]
    ->  elements_within(T, D1)
    ;   compound_name_arity(T, _, A),
        args_within(1, A, T, D1)
    ).

elements_within(L, D) :-
    (   L = [H|T] -> depth_within(H, D), elements_within(T, D)
    ;   depth_within(L, D)
    ).

args_within(I, A, T, D) :-
    (   I > A
    ->  true
    ;   arg(I, T, X), depth_within(X, D),
        I1 is I + 1, args_within(I1, A, T, D)
    ).

%!  text_size(+Term, -Size) is det.
%
%   About how much text Term is: a node counts one, a text its length
%   (shared parts counted as often as they occur). Counting stops past
%   max_model_size: a Size above it only says so.
text_size(Term, Size) :-
    kb_setting(max_model_size, Max),
    Cap is Max + 1,
    size_left(Term, Cap, Left),
    Size is Cap - max(Left, 0).

% memberchk/2 and subtract/3 go through the list one inference per element
% (in C, a list of long texts would be one step of any length).
stepwise_memberchk(X, L) :-
    once(lists:member(X, L)).

stepwise_subtract([], _, []).
stepwise_subtract([E|T], D, R) :-
    (   once(lists:member(E, D)) -> R = R1 ; R = [E|R1] ),
    stepwise_subtract(T, D, R1).

% The characters of a text argument: an atom, string or number, or a
% list of characters, codes or texts (as atomic_list_concat/2 takes them),
% each element at least one. A list longer than max_text_length is that
% long at least, and is not gone through.
text_length(T, N) :-
    (   atomic(T) -> atom_length(T, N)
    ;   list_length(T, Len)
    ->  (   max_text_length(Max), Len > Max
        ->  N = Len
        ;   foldl(element_length, T, 0, N)
        )
    ;   N = 0
    ).

% A code counts as one character (a code is at most 7 digits as text).
element_length(E, N0, N) :-
    (   integer(E), E >= 0, E =< 0x10FFFF -> N is N0 + 1
    ;   atomic(E) -> atom_length(E, L), N is N0 + max(1, L)
    ;   N is N0 + 1
    ).

% All the text a call of Pred on Args touches: the texts of its arguments,
% and a separator as often as it joins (atomic_list_concat/3).
texts_length(atomic_list_concat, [L, Sep, A], N) :- !,
    texts_length(any, [L, A], N0),
    text_length(Sep, NS),
    (   list_length(L, Len) -> Joins is max(0, Len - 1) ; Joins = 0 ),
    N is N0 + NS * max(1, Joins).
texts_length(_, Args, N) :-
    foldl([A, N0, N1]>>(text_length(A, L), N1 is N0 + L), Args, 0, N).

%   bounded_text(+Pred, +Args) calls Pred(Args...), a predicate on texts,
%   when all its texts together are at most max_text_length characters
%   (so that one step, a search in a text say, is short), and counts the
%   text each solution makes against max_text_per_call (atoms live outside
%   the stacks max_stack_bytes_per_call limits, and an enumeration such as
%   sub_atom/5 makes many).
bounded_text(Pred, Args) :-
    texts_length(Pred, Args, Total),
    max_text_length(Max),
    (   Total > Max -> too_long(max_text_length, Max) ; true ),
    codes_representable(Pred, Args),
    Goal =.. [Pred|Args],
    call(Goal),
    texts_length(Pred, Args, Made),
    text_made(Made).

% Text is made of codes only here (and by char_code/2): none may be one that
% no text outside Prolog can hold, NUL or half of a UTF-16 pair (U+D800 to
% U+DFFF), which JSON, the database and every reader would refuse or mangle.
codes_representable(Pred, [_, Codes]) :-
    memberchk(Pred, [atom_codes, string_codes]),
    is_list(Codes), !,
    forall(member(C, Codes), representable_code(C)).
codes_representable(_, _).

text_char_code(C, N) :-
    (   var(C), integer(N) -> representable_code(N) ; true ),
    char_code(C, N).

representable_code(C) :-
    (   integer(C), ( C =:= 0 ; C >= 0xD800, C =< 0xDFFF )
    ->  format(string(M), "code ~d (U+~|~`0t~16r~4+) cannot be written as text (NUL, or half of a UTF-16 pair): no text may hold it", [C, C]),
        domain_error(representable_code, M)
    ;   true
    ).

text_made(N) :-
    (   nb_current(reprise_text_made, N0) -> true ; N0 = 0 ),
    N1 is N0 + N,
    nb_setval(reprise_text_made, N1),
    kb_setting(max_text_per_call, Max),
    (   N1 > Max -> too_long(max_text_per_call, Max) ; true ).

:- multifile sandbox:safe_primitive/1.
% The bounded versions are as safe as what they bound (library(sandbox) is
% the second wall: see kb_sandbox).
sandbox:safe_primitive(kb_vocabulary:bounded_length(_, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_numlist(_, _, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_functor(_, _, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_univ(_, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_msort(_, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_sort(_, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_sort(_, _, _, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_list_to_set(_, _)).
sandbox:safe_primitive(kb_vocabulary:bounded_text(_, _)).
sandbox:safe_primitive(kb_vocabulary:text_char_code(_, _)).
sandbox:safe_primitive(kb_vocabulary:stepwise_memberchk(_, _)).
sandbox:safe_primitive(kb_vocabulary:stepwise_subtract(_, _, _)).
