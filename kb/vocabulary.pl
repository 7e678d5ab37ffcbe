:- module(kb_vocabulary,
          [ vocabulary/4,           % ?Name, ?Arity, ?Category, ?Summary
            vocabulary_goal/2,      % +Goal, -Implementation
            compile_body/2,         % +Body, -Compiled
            goal_reads/2,           % +Goal, -Reads:list
            enter_rule/2,           % +RuleId, -Outer (kb_rule_stack)
            leave_rule/1,           % +Outer (kb_rule_stack)
            rule_stack/1,           % -RuleIds:list (kb_rule_stack)
            rules_seen_running/1,   % -RuleIds:list (kb_rule_stack)
            note_error_rules/1,     % +Formal (kb_rule_stack)
            error_rules/2,          % +Formal, -RuleIds:list (kb_rule_stack)
            forget_rules/0,
            enter_user_rule/2,      % +RuleId, -Outer (kb_rule_meter)
            leave_user_rule/1,      % +Outer (kb_rule_meter)
            failed_user_rule/1,     % +Outer (kb_rule_meter)
            meter_rules/1,          % +Stack:list (kb_rule_meter)
            meter_off/0,            % (kb_rule_meter)
            user_rule/1,            % ?RuleId (kb_rule_meter)
            rule_spent/3,           % ?Account, ?RuleId, ?Inferences (kb_rule_meter)
            book_spent/1,           % +Account (kb_rule_meter)
            costliest_in_call/1,    % -RuleId (kb_rule_meter)
            forget_spent/1,         % +Account (kb_rule_meter)
            text_size/2,            % +Term, -Size (kb_bounded)
            depth_within/2          % +Term, +Max (kb_bounded)
          ]).
:- use_module(library(error), [permission_error/3, instantiation_error/1]).
:- use_module(ops, [op(_, _, _)]).
:- reexport(rule_stack, [enter_rule/2, leave_rule/1, rule_stack/1, rules_seen_running/1,
                         note_error_rules/1, error_rules/2]).
:- use_module(rule_stack, [forget_rule_stack/0]).
:- reexport(rule_meter, [enter_user_rule/2, leave_user_rule/1, failed_user_rule/1,
                         meter_rules/1, meter_off/0, user_rule/1, rule_spent/3, book_spent/1,
                         costliest_in_call/1, forget_spent/1]).
:- use_module(rule_meter, [forget_meter/0]).
:- reexport(bounded, [text_size/2, depth_within/2]).
% The bounded words, which the table below names as this module's (so a
% stored rule calls kb_vocabulary:bounded_length/2, ...).
:- use_module(bounded, [bounded_length/2, bounded_numlist/3, bounded_functor/3, bounded_univ/2,
                        bounded_msort/2, bounded_sort/2, bounded_sort/4, bounded_list_to_set/2,
                        bounded_text/2, text_char_code/2, stepwise_memberchk/2,
                        stepwise_subtract/3, forget_text_made/0]).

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
that refuse inputs longer than max_list_length or max_text_length
(kb_bounded), so a goal always reaches the next inference, where the time
and inference limits are checked.

    ?- compile_body((holds(arm = F), position(F, P)), B).
    B = (kb_world:holds(arm=F), kb_world:position(F, P)).
    ?- catch(compile_body(shell(ls), _), E, true).
    E = error(permission_error(call, vocabulary, shell(ls)), _).

While a clause added by a user runs, its rule id is on a stack
(kb_rule_stack: enter_rule/2, leave_rule/1, both backtrackable), so that
a limit that cuts a call off can name the rule that was running
(rule_stack/1), and an error one raises can name it too
(note_error_rules/1, error_rules/2); and what it costs is metered
(kb_rule_meter). This module exports those too, as it always has: it is
what the rest of the knowledge base knows of the rules users add, what
they may call and what they do while they run.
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
%   the knowledge K (kb_models:condition_reads/2 follows them). Used to
%   order sensor rules in strata.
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

%!  forget_rules is det.
%
%   A call starts: no rule has run, no text was made, nothing is metered.
forget_rules :-
    forget_rule_stack,
    forget_text_made,
    forget_meter.
